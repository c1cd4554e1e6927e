<script lang="ts">
  // A uPlot chart that follows its container's width. A new `options` object
  // rebuilds the chart; new `data` and resizes are cheap updates.
  import uPlot from 'uplot';
  import { untrack } from 'svelte';

  let {
    options,
    data,
    height = 260,
    label,
    testid,
  }: { options: Omit<uPlot.Options, 'width' | 'height'>; data: uPlot.AlignedData; height?: number; label: string; testid?: string } = $props();

  let container: HTMLDivElement | undefined = $state();
  let width = $state(0);
  const hasWidth = $derived(width > 0);
  let chart: uPlot | null = null;
  /** Points of the x series the chart holds now (what is drawn, for tests and readers). */
  let plotted = $state(0);

  $effect(() => {
    const el = container;
    if (!el) return;
    const ro = new ResizeObserver((entries) => {
      const w = Math.floor(entries[0]?.contentRect.width ?? 0);
      if (w > 0) width = w;
    });
    ro.observe(el);
    return () => ro.disconnect();
  });

  $effect(() => {
    const el = container;
    const opts = options;
    if (!el || !hasWidth) return;
    const c = new uPlot({ ...opts, width: untrack(() => width), height: untrack(() => height) }, untrack(() => data), el);
    chart = c;
    plotted = c.data[0]?.length ?? 0;
    return () => {
      c.destroy();
      if (chart === c) chart = null;
    };
  });

  $effect(() => {
    const w = width;
    const h = height;
    if (w > 0) untrack(() => chart)?.setSize({ width: w, height: h });
  });

  $effect(() => {
    const d = data;
    const c = untrack(() => chart);
    if (!c) return;
    c.setData(d);
    plotted = c.data[0]?.length ?? 0;
  });
</script>

<figure class="chart" aria-label={label} data-testid={testid} data-plotted-points={plotted}>
  <div bind:this={container} class="canvas"></div>
</figure>

<style>
  .chart { margin: 0; }
  .canvas { width: 100%; min-height: 40px; }
</style>
