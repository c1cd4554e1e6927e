<script lang="ts">
  import StationsPanel from '../lib/components/StationsPanel.svelte';
  import NewJobForm from '../lib/components/NewJobForm.svelte';
  import JobsTable from '../lib/components/JobsTable.svelte';
</script>

<div class="dashboard">
  <h1 class="visually-hidden">Dashboard</h1>
  <div class="side"><StationsPanel /></div>
  <div class="main">
    <NewJobForm />
    <JobsTable />
  </div>
</div>

<style>
  .dashboard { display: grid; grid-template-columns: minmax(300px, 400px) 1fr; gap: 14px; align-items: start; }
  .main { display: flex; flex-direction: column; gap: 14px; min-width: 0; }
  @media (max-width: 900px) { .dashboard { grid-template-columns: 1fr; } }
  .visually-hidden { position: absolute; width: 1px; height: 1px; overflow: hidden; clip: rect(0 0 0 0); white-space: nowrap; }
</style>
