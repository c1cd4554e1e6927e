// The live-event client for /api/v1/ws: typed message unions, request ids,
// topic reference counts, re-subscription after every reconnect, and capped
// exponential back-off with jitter. The only module that opens a WebSocket.
import type { ClientMessage, ResultMessage, ServerMessage, ServerMessageOf, ServerMessageType, Topic } from './types';

export type ConnectionState = 'connecting' | 'open' | 'reconnecting' | 'closed';

export interface LiveSocketOptions {
  /** Defaults to ws(s)://<this origin>/api/v1/ws. */
  url?: string;
  /** First retry delay [ms]; doubles per failed attempt. */
  initialDelayMs?: number;
  /** Cap of the retry delay [ms]. */
  maxDelayMs?: number;
  /** How long a request waits for its `result` [ms]. */
  requestTimeoutMs?: number;
}

type Handler<T extends ServerMessageType> = (msg: ServerMessageOf<T>) => void;
type AnyHandler = (msg: ServerMessage) => void;

interface Pending {
  resolve: (msg: ResultMessage) => void;
  reject: (err: Error) => void;
  timer: ReturnType<typeof setTimeout>;
}

function defaultUrl(): string {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${proto}//${location.host}/api/v1/ws`;
}

export class LiveSocket {
  private readonly url: string;
  private readonly initialDelayMs: number;
  private readonly maxDelayMs: number;
  private readonly requestTimeoutMs: number;

  private ws: WebSocket | null = null;
  private stopped = false;
  private attempt = 0;
  private retryTimer: ReturnType<typeof setTimeout> | null = null;
  private nextId = 1;
  private readonly pending = new Map<number, Pending>();
  private readonly topicRefs = new Map<Topic, number>();
  private readonly handlers = new Map<ServerMessageType, Set<AnyHandler>>();
  private readonly stateListeners = new Set<(s: ConnectionState) => void>();
  private readonly readyListeners = new Set<(reconnected: boolean) => void>();
  private everReady = false;
  private state: ConnectionState = 'connecting';
  private readonly onOnline = (): void => this.retryNow();

  constructor(opts: LiveSocketOptions = {}) {
    this.url = opts.url ?? defaultUrl();
    this.initialDelayMs = opts.initialDelayMs ?? 500;
    this.maxDelayMs = opts.maxDelayMs ?? 30_000;
    this.requestTimeoutMs = opts.requestTimeoutMs ?? 10_000;
    window.addEventListener('online', this.onOnline);
    this.connect();
  }

  /** Listen to one message type; returns the function that stops listening. */
  on<T extends ServerMessageType>(type: T, handler: Handler<T>): () => void {
    let set = this.handlers.get(type);
    if (!set) this.handlers.set(type, (set = new Set()));
    const h = handler as AnyHandler;
    set.add(h);
    return () => set.delete(h);
  }

  /** Connection state changes (called at once with the current state). */
  onState(listener: (s: ConnectionState) => void): () => void {
    this.stateListeners.add(listener);
    listener(this.state);
    return () => this.stateListeners.delete(listener);
  }

  /**
   * Called after each `hello` once the subscription is in place; `reconnected`
   * is true after a lost connection, when events may have been missed and the
   * caller should re-read state over REST.
   */
  onReady(listener: (reconnected: boolean) => void): () => void {
    this.readyListeners.add(listener);
    return () => this.readyListeners.delete(listener);
  }

  /**
   * Hold topics for as long as the caller needs them; the returned function
   * releases them. The server keeps one subscription per connection (a
   * subscribe replaces it), so the union of held topics is sent on each change
   * and after each reconnect.
   */
  hold(topics: Topic[]): () => void {
    for (const t of topics) this.topicRefs.set(t, (this.topicRefs.get(t) ?? 0) + 1);
    this.sendSubscription();
    let released = false;
    return () => {
      if (released) return;
      released = true;
      for (const t of topics) {
        const n = (this.topicRefs.get(t) ?? 0) - 1;
        if (n > 0) this.topicRefs.set(t, n);
        else this.topicRefs.delete(t);
      }
      this.sendSubscription();
    };
  }

  /** Close for good (logout): no reconnects, pending requests fail. */
  close(): void {
    this.stopped = true;
    window.removeEventListener('online', this.onOnline);
    if (this.retryTimer !== null) clearTimeout(this.retryTimer);
    this.retryTimer = null;
    const ws = this.ws;
    this.ws = null;
    if (ws) {
      ws.onopen = ws.onmessage = ws.onclose = ws.onerror = null;
      ws.close(1000, 'client closed');
    }
    this.failPending(new Error('connection closed'));
    this.setState('closed');
  }

  private connect(): void {
    if (this.stopped) return;
    this.setState(this.attempt === 0 && !this.everReady ? 'connecting' : 'reconnecting');
    let ws: WebSocket;
    try {
      ws = new WebSocket(this.url);
    } catch {
      this.scheduleRetry();
      return;
    }
    this.ws = ws;
    ws.onmessage = (ev: MessageEvent) => this.receive(ev.data);
    ws.onclose = () => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.failPending(new Error('connection lost'));
      this.scheduleRetry();
    };
    // An error is always followed by close; the retry is scheduled there.
    ws.onerror = () => undefined;
  }

  private scheduleRetry(): void {
    if (this.stopped) return;
    this.setState('reconnecting');
    const base = Math.min(this.maxDelayMs, this.initialDelayMs * 2 ** this.attempt);
    const delay = base / 2 + Math.random() * (base / 2); // jitter: many tabs must not retry in step
    this.attempt = Math.min(this.attempt + 1, 30);
    this.retryTimer = setTimeout(() => {
      this.retryTimer = null;
      this.connect();
    }, delay);
  }

  private retryNow(): void {
    if (this.stopped || this.retryTimer === null) return;
    clearTimeout(this.retryTimer);
    this.retryTimer = null;
    this.connect();
  }

  private receive(data: unknown): void {
    if (typeof data !== 'string') return;
    let msg: ServerMessage;
    try {
      msg = JSON.parse(data) as ServerMessage;
    } catch {
      return; // not ours to fix; the next message will do
    }
    if (typeof msg !== 'object' || msg === null || typeof msg.type !== 'string') return;

    if (msg.type === 'hello') {
      const reconnected = this.everReady;
      this.everReady = true;
      this.attempt = 0;
      this.setState('open');
      this.sendSubscription();
      for (const l of this.readyListeners) l(reconnected);
    } else if (msg.type === 'result' && msg.id !== null) {
      const p = this.pending.get(msg.id);
      if (p) {
        clearTimeout(p.timer);
        this.pending.delete(msg.id);
        if (msg.ok) p.resolve(msg);
        else p.reject(new Error(msg.error ?? 'request refused'));
      }
    }
    const set = this.handlers.get(msg.type);
    if (set) for (const h of [...set]) h(msg);
  }

  private sendSubscription(): void {
    if (this.state !== 'open') return; // sent on the next hello
    const topics = [...this.topicRefs.keys()].sort();
    this.request({ type: 'subscribe', id: this.nextId++, topics }).catch(() => {
      // A lost connection re-sends the subscription on the next hello; a refusal
      // leaves the previous one in place, which is all we can do.
    });
  }

  private request(msg: ClientMessage): Promise<ResultMessage> {
    const ws = this.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN) return Promise.reject(new Error('not connected'));
    return new Promise<ResultMessage>((resolve, reject) => {
      const timer = setTimeout(() => {
        this.pending.delete(msg.id);
        reject(new Error(`no answer to request ${msg.id}`));
      }, this.requestTimeoutMs);
      this.pending.set(msg.id, { resolve, reject, timer });
      ws.send(JSON.stringify(msg));
    });
  }

  private failPending(err: Error): void {
    for (const p of this.pending.values()) {
      clearTimeout(p.timer);
      p.reject(err);
    }
    this.pending.clear();
  }

  private setState(s: ConnectionState): void {
    if (s === this.state) return;
    this.state = s;
    for (const l of this.stateListeners) l(s);
  }
}
