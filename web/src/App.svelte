<script lang="ts">
  import { onMount } from 'svelte';
  import { session, restoreSession, signOut } from './lib/session';
  import { connection } from './lib/live';
  import { route, href } from './lib/router';
  import LoginPage from './pages/LoginPage.svelte';
  import DashboardPage from './pages/DashboardPage.svelte';
  import JobPage from './pages/JobPage.svelte';

  onMount(() => {
    void restoreSession();
  });

  const connectionText: Record<string, string> = {
    connecting: 'Connecting…',
    open: 'Live',
    reconnecting: 'Reconnecting…',
    closed: 'Offline',
  };
</script>

<div class="shell">
  <header class="topbar">
    <a class="brand" href={href.dashboard}>navcal</a>
    <span class="subtitle">GNSS/INS terminal calibration</span>
    {#if $session.status === 'authenticated'}
      <span class="spacer"></span>
      <span class="conn conn-{$connection}" data-testid="connection-state" title="Live event connection">
        <span class="dot" aria-hidden="true"></span>{connectionText[$connection]}
      </span>
      <span class="user" data-testid="current-user">{$session.user.username} <span class="muted">({$session.user.role})</span></span>
      <button class="secondary" type="button" onclick={() => void signOut()}>Sign out</button>
    {/if}
  </header>

  <main>
    {#if $session.status === 'checking'}
      <p class="muted" aria-live="polite">Checking session…</p>
    {:else if $session.status === 'anonymous'}
      <LoginPage notice={$session.notice} />
    {:else if $route.name === 'dashboard'}
      <DashboardPage />
    {:else if $route.name === 'job'}
      {#key $route.id}
        <JobPage id={$route.id} />
      {/key}
    {:else}
      <div class="panel">
        <h1>Page not found</h1>
        <p>There is no page at <code>{$route.path}</code>. <a href={href.dashboard}>Go to the dashboard</a>.</p>
      </div>
    {/if}
  </main>
</div>

<style>
  .shell { min-height: 100vh; display: flex; flex-direction: column; }
  .topbar {
    display: flex;
    align-items: center;
    gap: 14px;
    padding: 8px 18px;
    background: #1c2733;
    color: #e9edf2;
  }
  .brand { color: #fff; font-weight: 700; font-size: 1.1rem; text-decoration: none; letter-spacing: 0.02em; }
  .subtitle { color: #9fb0c2; font-size: 0.85rem; }
  .spacer { flex: 1; }
  .user { font-size: 0.9rem; }
  .user .muted { color: #9fb0c2; }
  .conn { display: inline-flex; align-items: center; gap: 6px; font-size: 0.85rem; color: #c9d3de; }
  .dot { width: 8px; height: 8px; border-radius: 50%; background: #8a96a3; }
  .conn-open .dot { background: #3ccf6e; }
  .conn-reconnecting .dot, .conn-connecting .dot { background: #f0b429; }
  .topbar button.secondary { background: transparent; color: #e9edf2; border-color: #5d6e80; padding: 3px 10px; }
  .topbar button.secondary:hover { background: #2a3948; }
  main { flex: 1; padding: 16px 18px; max-width: 1400px; width: 100%; margin: 0 auto; }
</style>
