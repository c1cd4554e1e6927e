<script lang="ts">
  import type { Result } from '../../api';
  import { formatMeasured } from '../format';
  import { itemLabel, quantityLabel } from '../labels';

  let { results }: { results: Result[] } = $props();

  const AXIS_ORDER = ['x', 'y', 'z', ''];
  const rows = $derived(
    [...results]
      .sort((a, b) =>
        a.item.localeCompare(b.item) ||
        a.quantity.localeCompare(b.quantity) ||
        AXIS_ORDER.indexOf(a.axis ?? '') - AXIS_ORDER.indexOf(b.axis ?? ''))
      .map((r) => ({ r, f: formatMeasured(r.value, r.U) })),
  );
</script>

<table class="data results" aria-label="Results" data-testid="results-table">
  <thead>
    <tr>
      <th>Item</th><th>Axis</th><th>Quantity</th><th class="num">Value</th><th>Unit</th><th class="num">U</th><th class="num">k</th>
    </tr>
  </thead>
  <tbody>
    {#each rows as { r, f }, i (i)}
      <tr data-testid="result-row" data-item={r.item} data-axis={r.axis ?? ''} data-quantity={r.quantity}>
        <td>{itemLabel(r.item)}</td>
        <td class="mono" data-col="axis">{r.axis !== undefined && r.axis !== '' ? r.axis : '—'}</td>
        <td data-col="quantity"><span class="mono">{r.quantity}</span> <span class="muted small">{quantityLabel(r.quantity) !== r.quantity ? quantityLabel(r.quantity) : ''}</span></td>
        <td class="num" data-col="value" data-raw={r.value}>{f.value}</td>
        <td class="mono" data-col="unit">{r.unit}</td>
        <td class="num" data-col="U" data-raw={r.U ?? ''}>{f.U}</td>
        <td class="num" data-col="k">{r.k ?? '—'}</td>
      </tr>
    {/each}
  </tbody>
</table>

<style>
  .results td.num { min-width: 7em; }
</style>
