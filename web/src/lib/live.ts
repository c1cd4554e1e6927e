// Live state of the lab: stations and jobs, loaded over REST and kept current
// by the WebSocket's job.updated / station.updated events. Components read
// these stores; only this module talks to the socket.
import { derived, get, readable, writable, type Readable } from 'svelte/store';
import { api, ApiProblem, LiveSocket, type ConnectionState, type Job, type SampleMessage, type Station } from '../api';
import { session } from './session';

export const connection = writable<ConnectionState>('closed');

export interface StationsState {
  loaded: boolean;
  stations: Station[];
  error: string | null;
}
export const stations = writable<StationsState>({ loaded: false, stations: [], error: null });

export interface JobsState {
  loaded: boolean;
  /** Every job seen (first page, older pages, events), by id. */
  byId: Map<number, Job>;
  nextCursor: string | null;
  loadingMore: boolean;
  error: string | null;
}
const emptyJobs = (): JobsState => ({ loaded: false, byId: new Map(), nextCursor: null, loadingMore: false, error: null });
export const jobs = writable<JobsState>(emptyJobs());

/** Jobs newest first. */
export const jobList: Readable<Job[]> = derived(jobs, (s) => [...s.byId.values()].sort((a, b) => b.id - a.id));

let socket: LiveSocket | null = null;
let stopSocket: (() => void) | null = null;

function message(e: unknown): string {
  return e instanceof ApiProblem ? e.userMessage : e instanceof Error ? e.message : String(e);
}

/**
 * Keep the newer of two snapshots of a job. A REST reply and a WebSocket event
 * can arrive in either order: the reply to a cancel, read while the job was
 * still running, may come after the event that says it was cancelled. Every
 * change of a job raises its `revision`, so an older snapshot never replaces
 * a newer one.
 */
function isOlder(incoming: Job, known: Job | undefined): boolean {
  return known !== undefined && (known.revision ?? 0) > (incoming.revision ?? 0);
}

/** Sets each job unless the map holds a newer snapshot of it. */
function setNewer(byId: Map<number, Job>, list: Job[]): void {
  for (const j of list) if (!isOlder(j, byId.get(j.id))) byId.set(j.id, j);
}

export function upsertJob(job: Job): void {
  jobs.update((s) => {
    if (isOlder(job, s.byId.get(job.id))) return s;
    const byId = new Map(s.byId);
    byId.set(job.id, job);
    return { ...s, byId };
  });
}

function upsertStation(st: Station): void {
  stations.update((s) => {
    const i = s.stations.findIndex((x) => x.id === st.id);
    const list = i < 0 ? [...s.stations, st] : s.stations.map((x, j) => (j === i ? st : x));
    return { ...s, stations: list };
  });
}

export async function refreshStations(): Promise<void> {
  try {
    const list = await api.listStations();
    stations.set({ loaded: true, stations: list, error: null });
  } catch (e) {
    stations.update((s) => ({ ...s, loaded: true, error: message(e) }));
  }
}

/** Re-read the first page of jobs, keeping older pages already loaded. */
export async function refreshJobs(): Promise<void> {
  try {
    const page = await api.listJobs({ limit: 50 });
    jobs.update((s) => {
      const byId = new Map(s.byId);
      setNewer(byId, page.jobs);
      return { ...s, loaded: true, byId, nextCursor: s.loaded && s.nextCursor !== null ? s.nextCursor : page.next_cursor, error: null };
    });
  } catch (e) {
    jobs.update((s) => ({ ...s, loaded: true, error: message(e) }));
  }
}

export async function loadOlderJobs(): Promise<void> {
  const s = get(jobs);
  if (s.nextCursor === null || s.loadingMore) return;
  jobs.update((x) => ({ ...x, loadingMore: true }));
  try {
    const page = await api.listJobs({ limit: 50, cursor: s.nextCursor });
    jobs.update((x) => {
      const byId = new Map(x.byId);
      setNewer(byId, page.jobs);
      return { ...x, byId, nextCursor: page.next_cursor, loadingMore: false, error: null };
    });
  } catch (e) {
    jobs.update((x) => ({ ...x, loadingMore: false, error: message(e) }));
  }
}

function start(): void {
  if (socket) return;
  const s = new LiveSocket();
  socket = s;
  const offs = [
    s.onState((st) => connection.set(st)),
    s.on('job.updated', (m) => upsertJob(m.job)),
    s.on('station.updated', (m) => upsertStation(m.station)),
    // Events may have been missed while disconnected: re-read state.
    s.onReady((reconnected) => {
      if (reconnected) void Promise.all([refreshStations(), refreshJobs()]);
    }),
    s.hold(['jobs', 'stations']),
  ];
  stopSocket = () => {
    for (const off of offs) off();
    s.close();
  };
  void Promise.all([refreshStations(), refreshJobs()]);
}

function stop(): void {
  sampleWindows.clear();
  stopSocket?.();
  stopSocket = null;
  socket = null;
  connection.set('closed');
  stations.set({ loaded: false, stations: [], error: null });
  jobs.set(emptyJobs());
}

session.subscribe((s) => {
  if (s.status === 'authenticated') start();
  else if (s.status === 'anonymous') stop();
});

/** One job, live: the REST copy first, then every job.updated. */
export function liveJob(id: number): Readable<{ job: Job | null; error: string | null }> {
  return readable<{ job: Job | null; error: string | null }>({ job: get(jobs).byId.get(id) ?? null, error: null }, (set) => {
    let error: string | null = null;
    const unsub = jobs.subscribe((s) => set({ job: s.byId.get(id) ?? null, error }));
    api.getJob(id).then(upsertJob, (e: unknown) => {
      error = message(e);
      set({ job: get(jobs).byId.get(id) ?? null, error });
    });
    return unsub;
  });
}

// ---- live samples -------------------------------------------------------------

/** The rolling window of a job's live samples, columnar for uPlot. */
export interface SampleWindow {
  /** Device time [s] since the first sample received in this view. */
  t_s: number[];
  gyro_x_dps: number[];
  gyro_y_dps: number[];
  gyro_z_dps: number[];
  /** The table's rate [°/s]; null where a sample did not carry it. */
  table_rate_dps: (number | null)[];
  /** Orientation of the unit on the table at the latest sample ("+x", …). */
  orientation: string | null;
  count: number;
}

const emptyWindow = (): SampleWindow => ({
  t_s: [], gyro_x_dps: [], gyro_y_dps: [], gyro_z_dps: [], table_rate_dps: [], orientation: null, count: 0,
});

/**
 * The job a sample belongs to. api/openapi.yaml names the field `job`; the
 * server's runner publishes `job_id` (with `station`, `table_rate_dps` and
 * `orientation`, which the schema admits as additional properties). Both are
 * read until the two agree.
 */
function sampleJob(m: SampleMessage): number | null {
  const jobId = m['job_id'];
  if (typeof jobId === 'number') return jobId;
  return typeof m.job === 'number' ? m.job : null;
}

/** One store per job and span, so that a component re-deriving its store gets the same one back. */
const sampleWindows = new Map<string, Readable<SampleWindow>>();

/**
 * Samples of one job over the last `spanS` seconds of device time. Holds the
 * `samples` topic while subscribed.
 *
 * The same (jobId, spanS) always returns the same store. A page that derives
 * the store from a prop (`$derived(sampleWindow(jobId))`) re-runs the derivation
 * whenever the object the prop is read from changes, which for a live job is
 * every progress event; a new store each time meant unsubscribing and
 * resubscribing several times a second, each time with an empty window, so the
 * plot never held more than a sample or two at 1× real time.
 */
export function sampleWindow(jobId: number, spanS = 60): Readable<SampleWindow> {
  const key = `${jobId}/${spanS}`;
  const known = sampleWindows.get(key);
  if (known) return known;
  const store = makeSampleWindow(jobId, spanS);
  sampleWindows.set(key, store);
  return store;
}

function makeSampleWindow(jobId: number, spanS: number): Readable<SampleWindow> {
  return readable<SampleWindow>(emptyWindow(), (set) => {
    const s = socket;
    if (!s) return undefined;
    let t0_ns: number | null = null;
    const w = emptyWindow();
    const off = s.on('sample', (m) => {
      if (sampleJob(m) !== jobId) return;
      const g = m.gyro_dps;
      if (typeof m.t_ns !== 'number' || !Array.isArray(g) || g.length < 3) return;
      if (t0_ns === null) t0_ns = m.t_ns;
      const t = (m.t_ns - t0_ns) * 1e-9;
      const last = w.t_s[w.t_s.length - 1];
      if (last !== undefined && t < last) return; // out of order: drop rather than fold the plot back
      w.t_s.push(t);
      w.gyro_x_dps.push(g[0] ?? NaN);
      w.gyro_y_dps.push(g[1] ?? NaN);
      w.gyro_z_dps.push(g[2] ?? NaN);
      const rate = m['table_rate_dps'];
      w.table_rate_dps.push(typeof rate === 'number' ? rate : null);
      const orientation = m['orientation'];
      if (typeof orientation === 'string') w.orientation = orientation;
      w.count += 1;
      let drop = 0;
      while (drop < w.t_s.length && (w.t_s[drop] ?? 0) < t - spanS) drop++;
      if (drop > 0) {
        w.t_s.splice(0, drop);
        w.gyro_x_dps.splice(0, drop);
        w.gyro_y_dps.splice(0, drop);
        w.gyro_z_dps.splice(0, drop);
        w.table_rate_dps.splice(0, drop);
      }
      set({ ...w });
    });
    const release = s.hold(['samples']);
    return () => {
      off();
      release();
    };
  });
}
