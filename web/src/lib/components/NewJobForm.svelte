<script lang="ts">
  import { api, ApiProblem, type JobCreate } from '../../api';
  import { stations, upsertJob } from '../live';
  import { href, navigate } from '../router';

  const DEFAULT_RATES = '5, 10, 20, 50, 100, 200';

  // What to run: a scale-factor job with its rates, or a whole calibration of a
  // kind (§7.1) at the specification's defaults.
  type What = 'scale_factor' | 'first' | 'subsequent' | 'in_use';
  const WHATS: { id: What; label: string; note: string }[] = [
    { id: 'scale_factor', label: 'Scale factor only', note: 'gyro scale factor K, nonlinearity and asymmetry per axis' },
    { id: 'first', label: 'First calibration', note: 'every item of §7.1 at the specification’s durations (about six hours of device time)' },
    { id: 'subsequent', label: 'Subsequent calibration', note: 'the checklist and the simulator items' },
    { id: 'in_use', label: 'In-use calibration', note: 'the checklist and the simulator items' },
  ];
  let what = $state<What>('scale_factor');
  const whatNote = $derived(WHATS.find((w) => w.id === what)?.note ?? '');
  let station = $state('');
  let rates = $state(DEFAULT_RATES);
  let busy = $state(false);
  let stationError = $state<string | null>(null);
  let ratesError = $state<string | null>(null);
  let formError = $state<string | null>(null);

  // Retrying the same body after a lost response reuses its Idempotency-Key so
  // the server replays the first answer instead of queueing a second job.
  let lastAttempt: { body: string; key: string; answered: boolean } | null = null;

  // Default to the first station that can take a job.
  $effect(() => {
    const list = $stations.stations;
    if (station === '' || !list.some((s) => s.id === station)) {
      station = (list.find((s) => s.state !== 'offline') ?? list[0])?.id ?? '';
    }
  });

  /** "5, 10, 20" → [5, 10, 20]; a message naming the bad entry otherwise. */
  function parseRates(text: string): number[] | string {
    const parts = text.split(',').map((p) => p.trim());
    if (parts.length === 1 && parts[0] === '') return 'Enter at least two rates in °/s, separated by commas.';
    const out: number[] = [];
    for (const [i, p] of parts.entries()) {
      const v = p === '' ? NaN : Number(p);
      if (!Number.isFinite(v)) return `Entry ${i + 1} (“${p}”) is not a number; list rates in °/s, separated by commas.`;
      out.push(v);
    }
    return out;
  }

  /** Place a server problem next to the field its JSON pointer names. */
  function showProblem(p: ApiProblem): void {
    const field = p.field ?? '';
    if (field === '/station' || field === 'station') stationError = p.userMessage;
    else if (/\/rates_dps(\/|$)/.test(field)) {
      const entry = /\/rates_dps\/(\d+)$/.exec(field)?.[1];
      ratesError = entry !== undefined ? `Entry ${Number(entry) + 1}: ${p.userMessage}` : p.userMessage;
    } else formError = field !== '' ? `${p.userMessage} (field ${field})` : p.userMessage;
  }

  async function submit(ev: SubmitEvent): Promise<void> {
    ev.preventDefault();
    stationError = ratesError = formError = null;
    if (station === '') {
      stationError = 'Choose a station.';
      return;
    }
    let request: JobCreate;
    if (what === 'scale_factor') {
      const parsed = parseRates(rates);
      if (typeof parsed === 'string') {
        ratesError = parsed;
        return;
      }
      request = { station, items: ['scale_factor'], params: { scale_factor: { rates_dps: parsed } } };
    } else {
      request = { station, kind: what };
    }
    const body = JSON.stringify(request);
    if (lastAttempt === null || lastAttempt.body !== body || lastAttempt.answered) {
      lastAttempt = { body, key: api.newIdempotencyKey(), answered: false };
    }
    const attempt = lastAttempt;
    busy = true;
    try {
      const job = await api.createJob(request, attempt.key);
      attempt.answered = true;
      upsertJob(job);
      navigate(href.job(job.id));
    } catch (e) {
      if (e instanceof ApiProblem) {
        if (e.status !== 0) attempt.answered = true;
        showProblem(e);
      } else formError = String(e);
    } finally {
      busy = false;
    }
  }
</script>

<section class="panel" aria-labelledby="new-job-heading">
  <header>
    <h2 id="new-job-heading">New job</h2>
    <span class="muted small" data-testid="new-job-note">{whatNote}</span>
  </header>
  <form onsubmit={submit} aria-label="New job" novalidate>
    <div class="field">
      <label for="new-job-what">What to run</label>
      <select id="new-job-what" bind:value={what}>
        {#each WHATS as w (w.id)}<option value={w.id}>{w.label}</option>{/each}
      </select>
    </div>
    <div class="field station">
      <label for="new-job-station">Station</label>
      <select
        id="new-job-station"
        bind:value={station}
        disabled={!$stations.loaded || $stations.stations.length === 0}
        aria-invalid={stationError !== null}
        aria-describedby={stationError !== null ? 'new-job-station-error' : undefined}
      >
        {#each $stations.stations as st (st.id)}
          <option value={st.id}>{st.id} — {st.name} ({st.state})</option>
        {/each}
      </select>
      {#if stationError}<span class="error" id="new-job-station-error" role="alert">{stationError}</span>{/if}
    </div>
    {#if what === 'scale_factor'}
    <div class="field rates">
      <label for="new-job-rates">Rates (°/s)</label>
      <input
        id="new-job-rates"
        bind:value={rates}
        inputmode="decimal"
        spellcheck="false"
        aria-invalid={ratesError !== null}
        aria-describedby={ratesError !== null ? 'new-job-rates-hint new-job-rates-error' : 'new-job-rates-hint'}
      />
      <span class="hint" id="new-job-rates-hint">Comma-separated magnitudes; each is run in both directions (±).</span>
      {#if ratesError}<span class="error" id="new-job-rates-error" role="alert" data-testid="rates-error">{ratesError}</span>{/if}
    </div>
    {/if}
    <div class="actions">
      <button type="submit" disabled={busy || station === ''}>{busy ? 'Starting…' : 'Start job'}</button>
    </div>
  </form>
  {#if formError}<p class="error-panel" role="alert" data-testid="new-job-error">{formError}</p>{/if}
</section>

<style>
  form { display: flex; flex-wrap: wrap; align-items: flex-start; gap: 14px; }
  .station select { min-width: 260px; }
  .rates { flex: 1; min-width: 260px; max-width: 480px; }
  .rates input { font-family: var(--mono); }
  .actions { padding-top: 20px; }
  .error-panel { margin: 10px 0 0; }
</style>
