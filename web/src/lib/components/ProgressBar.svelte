<script lang="ts">
  import { clampFraction, formatPercent } from '../format';

  let {
    value,
    label,
    message = '',
    compact = false,
    testid,
  }: { value: number | undefined; label: string; message?: string; compact?: boolean; testid?: string } = $props();

  const fraction = $derived(clampFraction(value));
  // One decimal in aria-valuenow so early progress (< 1 %) is not reported as 0.
  const percent = $derived(Math.round(fraction * 1000) / 10);
</script>

<div class="progress" class:compact>
  <div
    class="track"
    role="progressbar"
    aria-label={label}
    aria-valuemin={0}
    aria-valuemax={100}
    aria-valuenow={percent}
    aria-valuetext={message !== '' ? `${formatPercent(fraction)}: ${message}` : formatPercent(fraction)}
    data-testid={testid}
    data-progress={fraction}
  >
    <div class="fill" style:width="{fraction * 100}%"></div>
  </div>
  <span class="pct">{formatPercent(fraction)}</span>
</div>

<style>
  .progress { display: flex; align-items: center; gap: 8px; min-width: 120px; }
  .track {
    flex: 1;
    height: 12px;
    background: #e6e9ee;
    border: 1px solid #cdd3db;
    border-radius: 2px;
    overflow: hidden;
  }
  .fill { height: 100%; background: linear-gradient(#3b7dd0, #2a66b0); transition: width 0.3s ease; }
  .pct { font-family: var(--mono); font-size: 0.85rem; min-width: 3.8em; text-align: right; }
  .compact .track { height: 8px; }
  .compact .pct { font-size: 0.8rem; }
</style>
