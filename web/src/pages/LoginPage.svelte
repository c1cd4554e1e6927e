<script lang="ts">
  import { ApiProblem } from '../api';
  import { signIn } from '../lib/session';

  let { notice = null }: { notice?: string | null } = $props();

  let username = $state('');
  let password = $state('');
  let busy = $state(false);
  let error = $state<string | null>(null);

  async function submit(ev: SubmitEvent): Promise<void> {
    ev.preventDefault();
    busy = true;
    error = null;
    try {
      await signIn(username, password);
    } catch (e) {
      error = e instanceof ApiProblem ? e.userMessage : String(e);
      password = '';
    } finally {
      busy = false;
    }
  }
</script>

<div class="login panel">
  <h1>Sign in to navcal</h1>
  {#if notice && !error}
    <p class="notice-panel" role="status">{notice}</p>
  {/if}
  <form onsubmit={submit} aria-label="Sign in" novalidate>
    <div class="field">
      <label for="login-username">Username</label>
      <input id="login-username" name="username" autocomplete="username" required bind:value={username} />
    </div>
    <div class="field">
      <label for="login-password">Password</label>
      <input id="login-password" name="password" type="password" autocomplete="current-password" required bind:value={password} />
    </div>
    {#if error}
      <p class="error-panel" role="alert" data-testid="login-error">{error}</p>
    {/if}
    <button type="submit" disabled={busy || username === '' || password === ''}>{busy ? 'Signing in…' : 'Sign in'}</button>
  </form>
</div>

<style>
  .login { max-width: 360px; margin: 60px auto; padding: 20px 22px; }
  h1 { margin-bottom: 14px; }
  form { display: flex; flex-direction: column; gap: 12px; }
  form button { align-self: flex-start; }
  p { margin: 0 0 12px; }
  form p { margin: 0; }
</style>
