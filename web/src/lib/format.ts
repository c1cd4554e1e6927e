// Number and time formatting for results and tables.

/** Decimal exponent of a positive finite number, from its own digits (no log10 rounding). */
function exponentOf(x: number): number {
  return Number(x.toExponential().split('e')[1]);
}

function toFixedPlace(x: number, decimals: number): string {
  if (decimals >= 0) return x.toFixed(Math.min(decimals, 100));
  const step = 10 ** -decimals;
  return (Math.round(x / step) * step).toFixed(0);
}

/**
 * A measured value with its expanded uncertainty (GUM 7.2.6): U rounded to two
 * significant digits, the value rounded to the same decimal place. Without a
 * usable U the value keeps six significant digits.
 */
export function formatMeasured(value: number, U: number | null | undefined): { value: string; U: string } {
  if (!Number.isFinite(value)) return { value: String(value), U: formatU(U) };
  if (U === null || U === undefined || !Number.isFinite(U) || U <= 0) {
    return { value: formatSignificant(value, 6), U: formatU(U) };
  }
  const rounded = Number(U.toPrecision(2));
  const decimals = 1 - exponentOf(rounded);
  const v = toFixedPlace(value, decimals);
  return { value: v === '-0' || /^-0\.0*$/.test(v) ? v.slice(1) : v, U: toFixedPlace(rounded, decimals) };
}

function formatU(U: number | null | undefined): string {
  if (U === null || U === undefined) return '—';
  if (!Number.isFinite(U)) return String(U);
  if (U === 0) return '0';
  return formatSignificant(U, 2);
}

export function formatSignificant(x: number, digits: number): string {
  if (!Number.isFinite(x)) return String(x);
  if (x === 0) return '0';
  const e = exponentOf(Math.abs(x));
  if (e < -4 || e >= 9) return x.toExponential(digits - 1);
  return toFixedPlace(x, Math.max(0, digits - 1 - e));
}

/** ISO-8601 UTC → "2026-12-13 11:00:00Z"; empty input → "—". */
export function formatTimestamp(iso: string | null | undefined): string {
  if (iso === null || iso === undefined || iso === '') return '—';
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return d.toISOString().replace('T', ' ').replace(/\.\d+Z$/, 'Z');
}

export function formatPercent(fraction: number | undefined): string {
  const p = clampFraction(fraction) * 100;
  return `${p < 10 && p > 0 ? p.toFixed(1) : p.toFixed(0)} %`;
}

export function clampFraction(f: number | undefined): number {
  if (f === undefined || !Number.isFinite(f)) return 0;
  return Math.min(1, Math.max(0, f));
}
