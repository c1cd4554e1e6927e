<script lang="ts">
  import type uPlot from 'uplot';
  import { sampleWindow } from '../live';
  import UPlotChart from './UPlotChart.svelte';

  let { jobId, spanS = 60 }: { jobId: number; spanS?: number } = $props();

  const samples = $derived(sampleWindow(jobId, spanS));

  const options: Omit<uPlot.Options, 'width' | 'height'> = {
    scales: { x: { time: false } },
    legend: { live: true },
    cursor: { drag: { x: false, y: false } },
    axes: [
      { label: 'device time since first sample [s]', labelSize: 18 },
      { label: 'rate [°/s]', labelSize: 18, size: 60 },
    ],
    series: [
      { label: 't [s]', value: (_u, v) => (v == null ? '—' : v.toFixed(1)) },
      { label: 'gyro x', stroke: '#1f77b4', width: 1.5, value: (_u, v) => (v == null ? '—' : v.toFixed(3)) },
      { label: 'gyro y', stroke: '#2ca02c', width: 1.5, value: (_u, v) => (v == null ? '—' : v.toFixed(3)) },
      { label: 'gyro z', stroke: '#d62728', width: 1.5, value: (_u, v) => (v == null ? '—' : v.toFixed(3)) },
      { label: 'table rate', stroke: '#555', width: 1.5, dash: [6, 4], value: (_u, v) => (v == null ? '—' : v.toFixed(3)) },
    ],
  };

  const data = $derived<uPlot.AlignedData>([
    $samples.t_s,
    $samples.gyro_x_dps,
    $samples.gyro_y_dps,
    $samples.gyro_z_dps,
    $samples.table_rate_dps,
  ]);
</script>

<div class="live" data-testid="live-samples" data-sample-count={$samples.count}>
  <div class="caption small">
    <span>Gyro output and table rate, last {spanS} s of device time</span>
    {#if $samples.orientation}<span>orientation <span class="mono">{$samples.orientation}</span></span>{/if}
    <span class="muted">{$samples.count} samples received</span>
  </div>
  {#if $samples.count === 0}
    <p class="muted small waiting">Waiting for live samples from the station…</p>
  {/if}
  <UPlotChart {options} {data} height={280} label="Live gyro output and table rate" testid="live-chart" />
</div>

<style>
  .caption { display: flex; gap: 16px; margin-bottom: 4px; }
  .waiting { margin: 4px 0; }
</style>
