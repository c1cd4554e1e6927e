// Hash routing: #/ (dashboard) and #/jobs/<id>. The login form is not a route;
// it covers whatever route was asked for until a session exists.
import { readable } from 'svelte/store';

export type Route = { name: 'dashboard' } | { name: 'job'; id: number } | { name: 'not-found'; path: string };

export function parseRoute(hash: string): Route {
  const path = hash.replace(/^#/, '') || '/';
  if (path === '/' || path === '') return { name: 'dashboard' };
  const job = /^\/jobs\/(\d+)$/.exec(path);
  if (job?.[1] !== undefined) {
    const id = Number(job[1]);
    if (Number.isSafeInteger(id) && id > 0) return { name: 'job', id };
  }
  return { name: 'not-found', path };
}

export const route = readable<Route>(parseRoute(location.hash), (set) => {
  const update = (): void => set(parseRoute(location.hash));
  window.addEventListener('hashchange', update);
  return () => window.removeEventListener('hashchange', update);
});

export const href = {
  dashboard: '#/',
  job: (id: number): string => `#/jobs/${id}`,
};

export function navigate(to: string): void {
  location.hash = to.replace(/^#/, '');
}
