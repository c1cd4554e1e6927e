<script lang="ts">
  import { api, ApiProblem, type Result } from '../api';
  import { liveJob, upsertJob } from '../lib/live';
  import { formatTimestamp } from '../lib/format';
  import { ACTIVE_STATES, CANCELLABLE_STATES, RESULT_STATES, itemLabel } from '../lib/labels';
  import { href } from '../lib/router';
  import StateBadge from '../lib/components/StateBadge.svelte';
  import ProgressBar from '../lib/components/ProgressBar.svelte';
  import LiveSampleChart from '../lib/components/LiveSampleChart.svelte';
  import ResultsTable from '../lib/components/ResultsTable.svelte';
  import KErrorChart from '../lib/components/KErrorChart.svelte';
  import PromptsPanel from '../lib/components/PromptsPanel.svelte';
  import PlanList from '../lib/components/PlanList.svelte';
  import RoadUploads from '../lib/components/RoadUploads.svelte';

  let { id }: { id: number } = $props();

  const live = $derived(liveJob(id));
  const job = $derived($live.job);
  const jobState = $derived(job?.state ?? '');

  let results = $state<Result[] | null>(null);
  let resultsError = $state<string | null>(null);
  let resultsFor = '';
  let cancelling = $state(false);
  let cancelError = $state<string | null>(null);

  // Fetch results once the job reaches a state that has them (again after a
  // later state change such as approval, which may add rows).
  $effect(() => {
    const s = jobState;
    if (!RESULT_STATES.includes(s) || resultsFor === s) return;
    resultsFor = s;
    resultsError = null;
    api.getJobResults(id).then(
      (r) => (results = r),
      (e: unknown) => (resultsError = e instanceof ApiProblem ? e.userMessage : String(e)),
    );
  });

  async function cancel(): Promise<void> {
    cancelling = true;
    cancelError = null;
    try {
      upsertJob(await api.cancelJob(id));
    } catch (e) {
      cancelError = e instanceof ApiProblem ? e.userMessage : String(e);
    } finally {
      cancelling = false;
    }
  }

  /** Whether position or attitude is measured on the road (its logs are uploaded here). */
  const road = $derived.by(() => {
    const p = job?.params as Record<string, unknown> | undefined;
    const method = (k: string) => {
      const o = p?.[k];
      return typeof o === 'object' && o !== null ? (o as Record<string, unknown>)['method'] : undefined;
    };
    return method('position') === 'road' || method('attitude') === 'road';
  });
  const acceptsLogs = $derived(['queued', 'running', 'awaiting_operator', 'interrupted'].includes(jobState));

  const rates = $derived.by(() => {
    const sf = job?.params?.['scale_factor'];
    if (typeof sf !== 'object' || sf === null) return null;
    const r = (sf as Record<string, unknown>)['rates_dps'];
    return Array.isArray(r) && r.every((x) => typeof x === 'number') ? (r as number[]) : null;
  });
</script>

<nav class="crumbs small"><a href={href.dashboard}>Dashboard</a> › Job #{id}</nav>

{#if $live.error && !job}
  <div class="error-panel" role="alert">{$live.error}</div>
{:else if !job}
  <p class="muted">Loading job #{id}…</p>
{:else}
  <div class="page">
    <section class="panel summary" aria-labelledby="job-heading">
      <header>
        <h1 id="job-heading">Job #{job.id}</h1>
        <StateBadge state={job.state} testid="job-state" />
        <span class="spacer"></span>
        {#if CANCELLABLE_STATES.includes(job.state)}
          <button class="danger" type="button" disabled={cancelling} onclick={() => void cancel()}>{cancelling ? 'Cancelling…' : 'Cancel job'}</button>
        {/if}
      </header>
      {#if cancelError}<p class="error-panel" role="alert">{cancelError}</p>{/if}
      <dl class="meta">
        <dt>Station</dt><dd class="mono">{job.station}</dd>
        <dt>Items</dt><dd>{(job.items ?? []).map(itemLabel).join(', ')}</dd>
        {#if rates}<dt>Rates</dt><dd class="mono">± {rates.join(', ')} °/s</dd>{/if}
        <dt>Created</dt><dd class="mono">{formatTimestamp(job.created_at)}{#if job.created_by}<span class="muted by">by {job.created_by}</span>{/if}</dd>
        <dt>Started</dt><dd class="mono">{formatTimestamp(job.started_at)}</dd>
        <dt>Finished</dt><dd class="mono">{formatTimestamp(job.finished_at)}</dd>
      </dl>
      <div class="progress">
        <ProgressBar value={job.progress} label="Job progress" message={job.message ?? ''} testid="job-progress" />
        <p class="message" aria-live="polite" data-testid="job-message">{job.message ?? ''}</p>
      </div>
      {#if job.plan && job.plan.items.length > 0}<PlanList plan={job.plan} />{/if}
      {#if !ACTIVE_STATES.includes(job.state)}
        <p class="small"><a href="/api/v1/jobs/{job.id}/record.csv" download data-testid="record-download">Download the raw record (CSV, the layout of <code>navcal analyze imu</code>)</a></p>
      {/if}
    </section>

    {#if job.state === 'failed'}
      <section class="error-panel" role="alert" aria-label="Job failed" data-testid="job-failure">
        <h2>The job failed</h2>
        <p>{job.message !== undefined && job.message !== '' ? job.message : 'The server gave no reason.'}</p>
      </section>
    {:else if job.state === 'cancelled' || job.state === 'interrupted'}
      <section class="notice-panel" role="status" aria-label="Job {job.state}">
        <h2>{job.state === 'cancelled' ? 'The job was cancelled' : 'The job was interrupted'}</h2>
        {#if job.message}<p>{job.message}</p>{/if}
      </section>
    {/if}

    <PromptsPanel jobId={id} revision={job.revision ?? 0} jobState={job.state} />

    {#if road}<RoadUploads jobId={id} accepting={acceptsLogs} />{/if}

    {#if ACTIVE_STATES.includes(job.state)}
      <section class="panel" aria-labelledby="live-heading">
        <header><h2 id="live-heading">Live samples</h2></header>
        <LiveSampleChart jobId={id} />
      </section>
    {/if}

    {#if RESULT_STATES.includes(job.state)}
      <section class="panel" aria-labelledby="results-heading">
        <header><h2 id="results-heading">Results</h2></header>
        {#if resultsError}
          <p class="error-panel" role="alert">{resultsError}</p>
        {:else if results === null}
          <p class="muted">Loading results…</p>
        {:else if results.length === 0}
          <p class="muted">The job recorded no results.</p>
        {:else}
          <div class="results">
            <ResultsTable {results} />
            <KErrorChart {results} />
          </div>
        {/if}
      </section>
    {/if}
  </div>
{/if}

<style>
  .crumbs { margin-bottom: 8px; color: var(--muted); }
  .page { display: flex; flex-direction: column; gap: 14px; }
  .summary header { justify-content: flex-start; align-items: center; }
  .spacer { flex: 1; }
  .meta { display: grid; grid-template-columns: max-content 1fr; gap: 2px 14px; margin: 0 0 10px; }
  .meta dt { color: var(--muted); font-size: 0.85rem; }
  .meta dd { margin: 0; }
  .by { margin-left: 0.6em; }
  .progress { max-width: 720px; }
  .message { margin: 4px 0 0; min-height: 1.4em; }
  .error-panel h2, .notice-panel h2 { font-size: 1rem; margin-bottom: 4px; }
  .error-panel p, .notice-panel p { margin: 0; }
  .results { display: grid; grid-template-columns: max-content minmax(320px, 1fr); gap: 24px; align-items: start; }
  @media (max-width: 1200px) { .results { grid-template-columns: 1fr; } }
</style>
