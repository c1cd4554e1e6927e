<script lang="ts">
  import { jobs, jobList, loadOlderJobs } from '../live';
  import { formatTimestamp } from '../format';
  import { itemLabel } from '../labels';
  import { href } from '../router';
  import StateBadge from './StateBadge.svelte';
  import ProgressBar from './ProgressBar.svelte';
</script>

<section class="panel" aria-labelledby="jobs-heading">
  <header>
    <h2 id="jobs-heading">Jobs</h2>
    <span class="muted small">newest first</span>
  </header>
  {#if $jobs.error}
    <p class="error-panel" role="alert">{$jobs.error}</p>
  {/if}
  {#if !$jobs.loaded}
    <p class="muted">Loading jobs…</p>
  {:else if $jobList.length === 0}
    <p class="muted">No jobs yet. Start one with the form above.</p>
  {:else}
    <div class="scroll">
      <table class="data" aria-label="Jobs" data-testid="jobs-table">
        <thead>
          <tr>
            <th class="num">ID</th><th>Station</th><th>Items</th><th>State</th><th>Progress</th><th>Message</th><th>Created (UTC)</th><th>By</th>
          </tr>
        </thead>
        <tbody>
          {#each $jobList as job (job.id)}
            <tr data-testid="job-row-{job.id}">
              <td class="num"><a href={href.job(job.id)} aria-label="Job {job.id}">#{job.id}</a></td>
              <td class="mono">{job.station}</td>
              <td>{(job.items ?? []).map(itemLabel).join(', ')}</td>
              <td><StateBadge state={job.state} /></td>
              <td class="progress-cell"><ProgressBar value={job.progress} label="Progress of job {job.id}" compact /></td>
              <td class="message" title={job.message ?? ''}>{job.message ?? ''}</td>
              <td class="mono small">{formatTimestamp(job.created_at)}</td>
              <td>{job.created_by ?? ''}</td>
            </tr>
          {/each}
        </tbody>
      </table>
    </div>
    {#if $jobs.nextCursor !== null}
      <button class="secondary more" type="button" disabled={$jobs.loadingMore} onclick={() => void loadOlderJobs()}>
        {$jobs.loadingMore ? 'Loading…' : 'Load older jobs'}
      </button>
    {/if}
  {/if}
</section>

<style>
  .scroll { overflow-x: auto; }
  .progress-cell { width: 180px; }
  .message { max-width: 320px; overflow: hidden; text-overflow: ellipsis; color: var(--muted); font-size: 0.85rem; }
  .more { margin-top: 8px; }
</style>
