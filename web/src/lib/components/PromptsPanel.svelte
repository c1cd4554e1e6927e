<script lang="ts">
  // The questions the job puts to the operator (the appearance checklist, a
  // re-mount on a hardware station), answered in place. Re-read whenever the
  // job changes (its revision), so a new prompt shows as soon as it is asked.
  import { api, ApiProblem, type Prompt } from '../../api';

  let { jobId, revision, jobState }: { jobId: number; revision: number; jobState: string } = $props();

  let prompts = $state<Prompt[]>([]);
  let error = $state<string | null>(null);
  let busy = $state<string | null>(null);
  let remarks = $state<Record<string, string>>({});

  async function load(): Promise<void> {
    try {
      prompts = await api.getJobPrompts(jobId);
      error = null;
    } catch (e) {
      error = e instanceof ApiProblem ? e.userMessage : String(e);
    }
  }

  // While the job waits for the operator every change may be a new prompt;
  // otherwise once per state (progress updates come several times a second).
  const key = $derived(jobState === 'awaiting_operator' ? `${jobState}:${revision}` : jobState);
  $effect(() => {
    void key;
    void load();
  });

  async function answer(p: Prompt, choice: string): Promise<void> {
    busy = p.id;
    error = null;
    try {
      await api.answerPrompt(jobId, p.id, choice, remarks[p.id] ?? '');
      await load();
    } catch (e) {
      error = e instanceof ApiProblem ? e.userMessage : String(e);
      await load();
    } finally {
      busy = null;
    }
  }

  const open = $derived(prompts.filter((p) => !p.answered));
  const answered = $derived(prompts.filter((p) => p.answered));
</script>

{#if prompts.length > 0 || error}
  <section class="panel" aria-labelledby="prompts-heading" data-testid="prompts">
    <header><h2 id="prompts-heading">Operator</h2></header>
    {#if error}<p class="error-panel" role="alert">{error}</p>{/if}
    {#each open as p (p.id)}
      <div class="prompt open" data-testid="prompt" data-prompt-id={p.id} role="group" aria-label={p.text}>
        <p class="text">{p.text}</p>
        <label class="small">Remark <input type="text" maxlength="2000" bind:value={remarks[p.id]} /></label>
        <div class="choices">
          {#each p.choices as c (c)}
            <button type="button" class={c === 'fail' ? 'danger' : ''} disabled={busy !== null} onclick={() => void answer(p, c)}>{c}</button>
          {/each}
        </div>
      </div>
    {/each}
    {#if answered.length > 0}
      <details open={open.length === 0}>
        <summary class="small">{answered.length} answered</summary>
        <table class="small">
          <tbody>
            {#each answered as p (p.id)}
              <tr data-testid="prompt-answered" data-prompt-id={p.id}>
                <td>{p.text}</td>
                <td class="mono">{p.answer}</td>
                <td>{p.remark}</td>
                <td class="muted">{p.answered_by}</td>
              </tr>
            {/each}
          </tbody>
        </table>
      </details>
    {/if}
  </section>
{/if}

<style>
  .prompt { border-left: 3px solid var(--accent, #2563eb); padding: 6px 10px; margin-bottom: 10px; }
  .text { margin: 0 0 6px; font-weight: 600; }
  .choices { display: flex; gap: 8px; margin-top: 6px; }
  label input { margin-left: 6px; min-width: 22em; }
  td { padding: 2px 8px 2px 0; vertical-align: top; }
</style>
