<script lang="ts">
  // The job's plan: its items in the order the station runs them, each with its
  // planned device time and state, and the ETA while a station runs it.
  import type { JobPlan } from '../../api';
  import { formatTimestamp } from '../format';
  import { itemLabel } from '../labels';

  let { plan }: { plan: JobPlan } = $props();

  function duration(s: number): string {
    if (s <= 0) return '—';
    if (s < 120) return `${Math.round(s)} s`;
    if (s < 7200) return `${Math.round(s / 60)} min`;
    return `${(s / 3600).toFixed(1)} h`;
  }
</script>

<ol class="plan" data-testid="plan">
  {#each plan.items as it (it.item)}
    <li data-testid="plan-item" data-item={it.item} data-state={it.state} class={it.state}>
      <span class="name">{itemLabel(it.item)}</span>
      <span class="muted mono">{duration(it.planned_s)}</span>
      <span class="state small">{it.state.replace('_', ' ')}</span>
    </li>
  {/each}
</ol>
<p class="small muted">
  Device time planned: <span class="mono">{duration(plan.planned_s)}</span>
  {#if plan.eta}· acquisition should end <span class="mono" data-testid="eta">{formatTimestamp(plan.eta)}</span>{/if}
</p>

<style>
  .plan { list-style: none; padding: 0; margin: 0 0 4px; display: grid; grid-template-columns: repeat(auto-fill, minmax(200px, 1fr)); gap: 4px 12px; }
  .plan li { display: flex; gap: 8px; align-items: baseline; padding: 2px 6px; border-radius: 4px; }
  .plan li.running { background: var(--highlight, #eef4ff); font-weight: 600; }
  .plan li.done .name::before { content: '✓ '; }
  .plan li.not_run { opacity: 0.6; }
  .name { flex: 1; }
</style>
