// The REST client: JSON over fetch, same-origin cookies, CSRF header on unsafe
// methods, problem+json turned into ApiProblem. The only module that calls fetch.
import { ApiProblem } from './problem';
import type { Job, JobCreate, JobPage, MeResponse, Prompt, Result, RoadUpload, Session, Station } from './types';

const BASE = '/api/v1';
const UNSAFE = new Set(['POST', 'PUT', 'PATCH', 'DELETE']);

let csrfToken: string | null = null;
let onUnauthorized: (() => void) | null = null;

/** Called when an authenticated request is refused with 401 (the session expired). */
export function setUnauthorizedHandler(handler: (() => void) | null): void {
  onUnauthorized = handler;
}

interface RequestOptions {
  body?: unknown;
  /** Sent as it is (a file), instead of `body` as JSON. */
  raw?: Blob;
  query?: Record<string, string | number | undefined>;
  headers?: Record<string, string>;
  /** 401 is an expected answer (login, session probe): do not report an expired session. */
  expectUnauthorized?: boolean;
}

async function request<T>(method: string, path: string, opts: RequestOptions = {}): Promise<T> {
  const headers: Record<string, string> = { Accept: 'application/json, application/problem+json', ...opts.headers };
  let body: string | Blob | undefined;
  if (opts.raw !== undefined) {
    headers['Content-Type'] = 'application/octet-stream';
    body = opts.raw;
  } else if (opts.body !== undefined) {
    headers['Content-Type'] = 'application/json';
    body = JSON.stringify(opts.body);
  }
  if (UNSAFE.has(method) && csrfToken !== null) headers['X-CSRF-Token'] = csrfToken;

  let url = BASE + path;
  if (opts.query) {
    const q = new URLSearchParams();
    for (const [k, v] of Object.entries(opts.query)) if (v !== undefined) q.set(k, String(v));
    const s = q.toString();
    if (s !== '') url += '?' + s;
  }

  let res: Response;
  try {
    res = await fetch(url, { method, headers, body: body ?? null, credentials: 'same-origin', cache: 'no-store' });
  } catch (e) {
    throw ApiProblem.network(e);
  }

  const type = res.headers.get('Content-Type') ?? '';
  const isJson = /^application\/(problem\+)?json\b/i.test(type);
  let parsed: unknown = undefined;
  if (res.status !== 204 && isJson) {
    try {
      parsed = await res.json();
    } catch {
      throw new ApiProblem({ status: res.status, title: 'Malformed response', detail: `The server sent invalid JSON for ${method} ${path}.` });
    }
  }
  if (!res.ok) {
    if (res.status === 401 && !opts.expectUnauthorized) {
      csrfToken = null;
      onUnauthorized?.();
    }
    throw ApiProblem.fromBody(res.status, res.statusText, parsed);
  }
  if (res.status !== 204 && !isJson) {
    throw new ApiProblem({ status: res.status, title: 'Unexpected response', detail: `Expected JSON from ${method} ${path}, got "${type}".` });
  }
  return parsed as T;
}

export async function login(username: string, password: string): Promise<Session> {
  const s = await request<Session>('POST', '/auth/login', { body: { username, password }, expectUnauthorized: true });
  csrfToken = s.csrf_token;
  return s;
}

/** The current browser session, or null when there is none (401). */
export async function currentSession(): Promise<Session | null> {
  try {
    const me = await request<MeResponse>('GET', '/auth/me', { expectUnauthorized: true });
    if (!('user' in me)) return null; // a bearer-token identity has no browser session
    csrfToken = me.csrf_token;
    return me;
  } catch (e) {
    if (e instanceof ApiProblem && e.status === 401) {
      csrfToken = null;
      return null;
    }
    throw e;
  }
}

export async function logout(): Promise<void> {
  try {
    await request<void>('POST', '/auth/logout', { expectUnauthorized: true });
  } finally {
    csrfToken = null;
  }
}

export async function listStations(): Promise<Station[]> {
  return (await request<{ stations: Station[] }>('GET', '/stations')).stations;
}

export function listJobs(page: { limit?: number; cursor?: string | null } = {}): Promise<JobPage> {
  return request<JobPage>('GET', '/jobs', { query: { limit: page.limit ?? 50, cursor: page.cursor ?? undefined } });
}

/**
 * Queue a job. `idempotencyKey` lets a retry after a lost response replay the
 * first answer instead of queueing a second job; use a new key for a new body.
 */
export function createJob(job: JobCreate, idempotencyKey?: string): Promise<Job> {
  const headers: Record<string, string> = {};
  if (idempotencyKey !== undefined) headers['Idempotency-Key'] = idempotencyKey;
  return request<Job>('POST', '/jobs', { body: job, headers });
}

export function getJob(id: number): Promise<Job> {
  return request<Job>('GET', `/jobs/${encodeURIComponent(String(id))}`);
}

export async function getJobResults(id: number): Promise<Result[]> {
  return (await request<{ results: Result[] }>('GET', `/jobs/${encodeURIComponent(String(id))}/results`)).results;
}

export async function getJobStreams(id: number): Promise<{ name: string; count: number; sha256: string }[]> {
  return (await request<{ streams: { name: string; count: number; sha256: string }[] }>('GET', `/jobs/${encodeURIComponent(String(id))}/streams`)).streams;
}

export async function getJobPrompts(id: number): Promise<Prompt[]> {
  return (await request<{ prompts: Prompt[] }>('GET', `/jobs/${encodeURIComponent(String(id))}/prompts`)).prompts;
}

export function answerPrompt(id: number, promptId: string, answer: string, remark: string): Promise<Prompt> {
  const body: { answer: string; remark?: string } = { answer };
  if (remark !== '') body.remark = remark;
  return request<Prompt>('POST', `/jobs/${encodeURIComponent(String(id))}/prompts/${encodeURIComponent(promptId)}`, { body });
}

/** One log of a road test, sent as the request body (the format is detected by the server). */
export function uploadRoadLog(id: number, log: 'reference' | 'terminal', file: Blob): Promise<RoadUpload> {
  return request<RoadUpload>('POST', `/jobs/${encodeURIComponent(String(id))}/uploads/${log}`, { raw: file });
}

export function cancelJob(id: number): Promise<Job> {
  return request<Job>('POST', `/jobs/${encodeURIComponent(String(id))}/cancel`);
}

/** A random key for `Idempotency-Key` (works outside secure contexts, unlike randomUUID). */
export function newIdempotencyKey(): string {
  const bytes = new Uint8Array(16);
  crypto.getRandomValues(bytes);
  return Array.from(bytes, (b) => b.toString(16).padStart(2, '0')).join('');
}
