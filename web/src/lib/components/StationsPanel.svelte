<script lang="ts">
  import type { Device } from '../../api';
  import { stations } from '../live';
  import { href } from '../router';
  import StateBadge from './StateBadge.svelte';

  /** A device's optional text property (the schema lets servers add fields). */
  function prop(d: Device, key: string): string {
    const v = d[key];
    return typeof v === 'string' && v !== '' ? v : '—';
  }
</script>

<section class="panel" aria-labelledby="stations-heading">
  <header>
    <h2 id="stations-heading">Stations</h2>
    {#if $stations.loaded}<span class="muted small">{$stations.stations.length} configured</span>{/if}
  </header>
  {#if $stations.error}
    <p class="error-panel" role="alert">{$stations.error}</p>
  {/if}
  {#if !$stations.loaded}
    <p class="muted">Loading stations…</p>
  {:else if $stations.stations.length === 0}
    <p class="muted">No stations are configured on this server.</p>
  {:else}
    <ul class="stations">
      {#each $stations.stations as st (st.id)}
        <li class="station" data-testid="station-{st.id}" aria-label="Station {st.id}">
          <div class="head">
            <span class="id mono">{st.id}</span>
            <span class="name">{st.name}</span>
            {#if typeof st['kind'] === 'string'}<span class="muted small">{st['kind']}</span>{/if}
            <span class="spacer"></span>
            <StateBadge state={st.state} testid="station-state" />
          </div>
          <div class="meta small">
            Current job:
            {#if typeof st.current_job === 'number'}
              <a href={href.job(st.current_job)} data-testid="station-current-job">#{st.current_job}</a>
            {:else}
              <span class="muted">none</span>
            {/if}
            {#if typeof st['queue_length'] === 'number'}
              · queued: <span class="mono">{st['queue_length']}</span>
            {/if}
          </div>
          {#if st.devices && st.devices.length > 0}
            <table class="data devices" aria-label="Devices of {st.id}">
              <thead><tr><th>Device</th><th>Protocol</th><th>Endpoint</th>{#if st.devices.some((d) => typeof d.state === 'string')}<th>State</th>{/if}</tr></thead>
              <tbody>
                {#each st.devices as d, i (i)}
                  <tr>
                    <td>{d.kind}{#if typeof d.name === 'string'} <span class="muted">{d.name}</span>{/if}</td>
                    <td class="mono">{prop(d, 'protocol')}</td>
                    <td class="mono">{prop(d, 'endpoint')}</td>
                    {#if st.devices.some((x) => typeof x.state === 'string')}<td>{prop(d, 'state')}</td>{/if}
                  </tr>
                {/each}
              </tbody>
            </table>
          {/if}
        </li>
      {/each}
    </ul>
  {/if}
</section>

<style>
  .stations { list-style: none; margin: 0; padding: 0; display: flex; flex-direction: column; gap: 10px; }
  .station { border: 1px solid var(--border); border-radius: 3px; padding: 8px 10px; }
  .head { display: flex; align-items: center; gap: 10px; }
  .id { font-weight: 700; }
  .spacer { flex: 1; }
  .meta { margin: 4px 0 6px; }
  .devices th, .devices td { padding: 2px 6px; font-size: 0.85rem; }
</style>
