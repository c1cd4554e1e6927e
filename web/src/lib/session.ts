// Who is signed in. The session itself is the server's HttpOnly cookie; this
// store only mirrors whether one exists and whose it is.
import { writable } from 'svelte/store';
import { api, ApiProblem, type User } from '../api';

export type SessionState =
  | { status: 'checking' }
  | { status: 'anonymous'; notice: string | null }
  | { status: 'authenticated'; user: User };

export const session = writable<SessionState>({ status: 'checking' });

api.setUnauthorizedHandler(() => {
  session.set({ status: 'anonymous', notice: 'Your session has ended. Sign in again to continue.' });
});

/** Probe for an existing session (page load). */
export async function restoreSession(): Promise<void> {
  try {
    const s = await api.currentSession();
    session.set(s ? { status: 'authenticated', user: s.user } : { status: 'anonymous', notice: null });
  } catch (e) {
    session.set({ status: 'anonymous', notice: e instanceof ApiProblem ? e.userMessage : String(e) });
  }
}

/** Sign in; throws ApiProblem on refusal (the caller shows its detail). */
export async function signIn(username: string, password: string): Promise<void> {
  const s = await api.login(username, password);
  session.set({ status: 'authenticated', user: s.user });
}

export async function signOut(): Promise<void> {
  try {
    await api.logout();
  } finally {
    session.set({ status: 'anonymous', notice: null });
  }
}
