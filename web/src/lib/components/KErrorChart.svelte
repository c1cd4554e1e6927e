<script lang="ts">
  // Scale-factor error per axis with its expanded uncertainty as error bars.
  import type uPlot from 'uplot';
  import type { Result } from '../../api';
  import UPlotChart from './UPlotChart.svelte';

  let { results }: { results: Result[] } = $props();

  const rows = $derived(
    results
      .filter((r) => r.quantity === 'K_error_ppm' && Number.isFinite(r.value))
      .sort((a, b) => (a.axis ?? '').localeCompare(b.axis ?? '')),
  );

  const data = $derived<uPlot.AlignedData>([rows.map((_, i) => i), rows.map((r) => r.value)]);

  function halfWidth(r: Result | undefined): number {
    return r && typeof r.U === 'number' && Number.isFinite(r.U) ? r.U : 0;
  }

  const options = $derived.by<Omit<uPlot.Options, 'width' | 'height'>>(() => {
    const list = rows;
    const labels = list.map((r) => (r.axis !== undefined && r.axis !== '' ? r.axis : '—'));
    const lo = Math.min(0, ...list.map((r) => r.value - halfWidth(r)));
    const hi = Math.max(0, ...list.map((r) => r.value + halfWidth(r)));
    const pad = (hi - lo) * 0.15 || 1;
    return {
      legend: { show: false },
      cursor: { show: false },
      scales: {
        x: { time: false, range: () => [-0.5, Math.max(0.5, list.length - 0.5)] },
        y: { range: () => [lo - pad, hi + pad] },
      },
      axes: [
        {
          label: 'axis',
          labelSize: 18,
          splits: () => list.map((_, i) => i),
          values: (_u, splits) => splits.map((s) => labels[s] ?? ''),
          grid: { show: false },
        },
        { label: 'K error [ppm]', labelSize: 18, size: 60 },
      ],
      series: [
        {},
        {
          label: 'K error',
          stroke: '#1f5fa8',
          fill: '#1f5fa8',
          paths: () => null,
          points: { show: true, size: 9, fill: '#1f5fa8' },
        },
      ],
      hooks: {
        draw: [
          (u: uPlot) => {
            const ctx = u.ctx;
            const px = devicePixelRatio;
            ctx.save();
            ctx.strokeStyle = '#1f5fa8';
            ctx.lineWidth = 1.5 * px;
            // zero line: a scale-factor error is read against it
            const y0 = u.valToPos(0, 'y', true);
            ctx.setLineDash([4 * px, 4 * px]);
            ctx.strokeStyle = '#888';
            ctx.beginPath();
            ctx.moveTo(u.bbox.left, y0);
            ctx.lineTo(u.bbox.left + u.bbox.width, y0);
            ctx.stroke();
            ctx.setLineDash([]);
            ctx.strokeStyle = '#1f5fa8';
            list.forEach((r, i) => {
              const U = halfWidth(r);
              if (U <= 0) return;
              const x = u.valToPos(i, 'x', true);
              const top = u.valToPos(r.value + U, 'y', true);
              const bottom = u.valToPos(r.value - U, 'y', true);
              const cap = 6 * px;
              ctx.beginPath();
              ctx.moveTo(x, top);
              ctx.lineTo(x, bottom);
              ctx.moveTo(x - cap, top);
              ctx.lineTo(x + cap, top);
              ctx.moveTo(x - cap, bottom);
              ctx.lineTo(x + cap, bottom);
              ctx.stroke();
            });
            ctx.restore();
          },
        ],
      },
    };
  });
</script>

{#if rows.length > 0}
  <div class="kerr">
    <p class="caption small">Scale-factor error per axis; bars are the expanded uncertainty ±U{#if rows[0]?.k !== undefined} (k = {rows[0]?.k}){/if}.</p>
    <UPlotChart {options} {data} height={240} label="Scale-factor error per axis with expanded uncertainty" testid="k-error-chart" />
  </div>
{/if}

<style>
  .caption { margin: 0 0 4px; }
</style>
