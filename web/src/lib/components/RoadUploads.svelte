<script lang="ts">
  // The two logs of a road test (§7.2.5.2), uploaded to the job: the reference
  // system's and the terminal's. The server detects the format; what it read
  // (format, epochs, rejected lines, SHA-256) is shown.
  import { api, ApiProblem, type RoadUpload } from '../../api';

  let { jobId, accepting }: { jobId: number; accepting: boolean } = $props();

  type Log = 'reference' | 'terminal';
  let done = $state<Partial<Record<Log, RoadUpload>>>({});
  let errors = $state<Partial<Record<Log, string>>>({});
  let busy = $state<Log | null>(null);
  /** Epochs of each log already on the job's record (uploaded earlier, or from another client). */
  let stored = $state<Partial<Record<Log, number>>>({});

  $effect(() => {
    void api.getJobStreams(jobId).then(
      (list) => {
        const s: Partial<Record<Log, number>> = {};
        for (const x of list) if (x.name === 'road.reference' || x.name === 'road.terminal') s[x.name.slice(5) as Log] = x.count;
        stored = s;
      },
      () => undefined,
    );
  });

  async function upload(log: Log, ev: Event): Promise<void> {
    const input = ev.currentTarget as HTMLInputElement;
    const file = input.files?.[0];
    if (!file) return;
    busy = log;
    errors = { ...errors, [log]: undefined };
    try {
      done = { ...done, [log]: await api.uploadRoadLog(jobId, log, file) };
    } catch (e) {
      errors = { ...errors, [log]: e instanceof ApiProblem ? e.userMessage : String(e) };
    } finally {
      busy = null;
      input.value = '';
    }
  }
</script>

<section class="panel" aria-labelledby="road-heading" data-testid="road-uploads">
  <header><h2 id="road-heading">Road test logs</h2></header>
  <p class="small muted">Upload the reference system's log and the terminal's log of the same drive ($GPFPD, NMEA, NovAtel, sbgCenter or navcal CSV). A log cannot be replaced once uploaded.</p>
  {#each ['reference', 'terminal'] as const as log (log)}
    <div class="log">
      <label>{log === 'reference' ? 'Reference log' : 'Terminal log'}
        <input type="file" disabled={!accepting || busy !== null || done[log] !== undefined || stored[log] !== undefined} onchange={(e) => void upload(log, e)} />
      </label>
      {#if busy === log}<span class="muted small">uploading…</span>{/if}
      {#if done[log]}
        {@const u = done[log]}
        <span class="small" data-testid="road-upload-{log}">{u?.format}, {u?.epochs} epochs, {u?.rejected_lines} rejected lines · <span class="mono">sha256 {u?.sha256.slice(0, 12)}…</span></span>
      {/if}
      {#if !done[log] && stored[log] !== undefined}<span class="small" data-testid="road-stored-{log}">on the record: {stored[log]} epochs</span>{/if}
      {#if errors[log]}<p class="error-panel" role="alert">{errors[log]}</p>{/if}
    </div>
  {/each}
</section>

<style>
  .log { margin: 6px 0; display: flex; gap: 10px; align-items: baseline; flex-wrap: wrap; }
  .log input { margin-left: 8px; }
</style>
