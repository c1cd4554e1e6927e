<script lang="ts">
  import { stateLabel } from '../labels';

  let { state, testid }: { state: string; testid?: string } = $props();
</script>

<span class="badge s-{state}" data-state={state} data-testid={testid}>{stateLabel(state)}</span>

<style>
  .badge {
    display: inline-block;
    padding: 1px 8px;
    border-radius: 10px;
    font-size: 0.8rem;
    font-weight: 600;
    border: 1px solid #c3cad3;
    background: #eef0f3;
    color: #3d4650;
    white-space: nowrap;
  }
  .s-running, .s-busy, .s-analysing { background: #e5effa; border-color: #9dbde3; color: #1f5fa8; }
  .s-awaiting_operator { background: #fff4de; border-color: #e8c37a; color: #8a5a00; }
  .s-done, .s-approved, .s-issued, .s-idle { background: #e6f4ea; border-color: #9fd0ad; color: #1e7a3c; }
  .s-in_review { background: #f1ebfa; border-color: #c4acec; color: #5b3a9a; }
  .s-failed, .s-fault, .s-offline, .s-interrupted { background: #fcebea; border-color: #e8a9a4; color: #b3261e; }
  .s-cancelled { background: #f1f1f1; border-color: #c8c8c8; color: #666; }
</style>
