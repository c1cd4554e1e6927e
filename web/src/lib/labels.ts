// Lab wording for the API's identifiers.
import type { CalibrationItem, JobState } from '../api';

const ITEM_LABELS: Record<CalibrationItem, string> = {
  appearance: 'Appearance',
  scale_factor: 'Scale factor',
  bias: 'Bias',
  misalignment: 'Misalignment',
  velocity: 'Velocity',
  position: 'Position',
  attitude: 'Attitude',
  outage_hold: 'Outage hold',
  accel: 'Accelerometer',
  bias_stability: 'Bias stability',
};

export function itemLabel(item: string): string {
  return (ITEM_LABELS as Record<string, string>)[item] ?? item;
}

const STATE_LABELS: Record<JobState, string> = {
  queued: 'Queued',
  running: 'Running',
  awaiting_operator: 'Awaiting operator',
  analysing: 'Analysing',
  in_review: 'In review',
  approved: 'Approved',
  issued: 'Issued',
  done: 'Done',
  failed: 'Failed',
  cancelled: 'Cancelled',
  interrupted: 'Interrupted',
};

export function stateLabel(state: string): string {
  return (STATE_LABELS as Record<string, string>)[state] ?? state;
}

/** States in which a job still moves (progress and samples may arrive). */
export const ACTIVE_STATES: readonly string[] = ['queued', 'running', 'awaiting_operator', 'analysing'];
/** States in which the job's results are recorded. */
export const RESULT_STATES: readonly string[] = ['done', 'in_review', 'approved', 'issued'];
/** States a job can be cancelled from. */
export const CANCELLABLE_STATES: readonly string[] = ['queued', 'running', 'awaiting_operator'];

const QUANTITY_LABELS: Record<string, string> = {
  K: 'Scale factor K',
  K_error_ppm: 'Scale-factor error',
  nonlinearity_ppm: 'Scale-factor nonlinearity',
  asymmetry_ppm: 'Scale-factor asymmetry',
};

export function quantityLabel(q: string): string {
  return QUANTITY_LABELS[q] ?? q;
}
