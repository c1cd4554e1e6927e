import type { Problem } from './types';

/**
 * An RFC 9457 problem returned by the server (or made up here when the server
 * could not be reached: status 0). `field` is the JSON pointer into the request
 * body, or the parameter name, that the server blames; null when none.
 */
export class ApiProblem extends Error {
  readonly status: number;
  readonly title: string;
  readonly detail: string;
  readonly field: string | null;
  readonly type: string;

  constructor(p: { status: number; title: string; detail?: string | undefined; field?: string | undefined; type?: string | undefined }) {
    super(p.detail !== undefined && p.detail !== '' ? p.detail : p.title);
    this.name = 'ApiProblem';
    this.status = p.status;
    this.title = p.title;
    this.detail = p.detail ?? '';
    this.field = p.field !== undefined && p.field !== '' ? p.field : null;
    this.type = p.type ?? 'about:blank';
  }

  /** The sentence to show a user: the detail when the server gave one, else the title. */
  get userMessage(): string {
    return this.detail !== '' ? this.detail : this.title;
  }

  static fromBody(status: number, statusText: string, body: unknown): ApiProblem {
    if (isProblem(body)) {
      return new ApiProblem({ status: body.status, title: body.title, detail: body.detail, field: body.field, type: body.type });
    }
    return new ApiProblem({
      status,
      title: statusText !== '' ? statusText : `HTTP ${status}`,
      detail: `The server answered ${status}${statusText !== '' ? ` ${statusText}` : ''} without details.`,
    });
  }

  static network(cause: unknown): ApiProblem {
    const why = cause instanceof Error ? cause.message : String(cause);
    return new ApiProblem({
      status: 0,
      title: 'Server unreachable',
      detail: `Cannot reach the navcal server (${why}). Check that it is running and try again.`,
    });
  }
}

function isProblem(body: unknown): body is Problem {
  if (typeof body !== 'object' || body === null) return false;
  const b = body as Record<string, unknown>;
  return typeof b['status'] === 'number' && typeof b['title'] === 'string' &&
    (b['detail'] === undefined || typeof b['detail'] === 'string') &&
    (b['field'] === undefined || typeof b['field'] === 'string');
}
