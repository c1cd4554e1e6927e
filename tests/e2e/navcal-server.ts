// Starts the real navcal server on a fresh data directory and the built web UI,
// reads its URL and first-admin credentials from stdout, and stops it.
import { test as base } from '@playwright/test';
import { spawn, type ChildProcess } from 'node:child_process';
import { createWriteStream, existsSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));

export interface NavcalServer {
  url: string;
  username: string;
  password: string;
  dataDir: string;
  logPath: string;
  /** SIGTERM, then SIGKILL after 5 s; resolves when the process has exited. */
  stop(): Promise<void>;
}

function required(): { bin: string; webRoot: string } {
  const bin = process.env['NAVCAL_BIN'];
  if (bin === undefined || bin === '') {
    throw new Error(
      'NAVCAL_BIN is not set. Point it at the navcal executable, e.g. ' +
        'NAVCAL_BIN=$PWD/build/dev/app/navcal npm --prefix tests/e2e test (CTest sets it for you).',
    );
  }
  if (!existsSync(bin)) throw new Error(`NAVCAL_BIN=${bin} does not exist; build the navcal target first.`);
  const webRoot = path.resolve(process.env['NAVCAL_WEB_ROOT'] ?? path.join(here, '../../web/dist'));
  if (!existsSync(path.join(webRoot, 'index.html'))) {
    throw new Error(`${webRoot}/index.html is missing; build the UI first: npm --prefix web ci && npm --prefix web run build`);
  }
  return { bin, webRoot };
}

export interface StartOptions {
  /** The virtual station's clock, × real time (200 by default; 1 is what hardware does). */
  virtualSpeed?: number;
  startupTimeoutMs?: number;
}

export async function startNavcal(logPath: string, opts: StartOptions = {}): Promise<NavcalServer> {
  const startupTimeoutMs = opts.startupTimeoutMs ?? 30_000;
  const { bin, webRoot } = required();
  const dataDir = mkdtempSync(path.join(tmpdir(), 'navcal-e2e-'));
  const args = ['serve', '--listen', '127.0.0.1:0', '--data-dir', dataDir, '--virtual-speed', String(opts.virtualSpeed ?? 200), '--web-root', webRoot];
  const log = createWriteStream(logPath);
  log.write(`$ ${bin} ${args.join(' ')}\n`);

  const child: ChildProcess = spawn(bin, args, { stdio: ['ignore', 'pipe', 'pipe'] });
  const exited = new Promise<void>((resolve) => child.once('exit', () => resolve()));
  // Never leave a server behind, even when the runner itself is torn down.
  const killOnExit = (): void => {
    if (child.exitCode === null && child.signalCode === null) child.kill('SIGKILL');
  };
  process.once('exit', killOnExit);

  async function stop(): Promise<void> {
    process.removeListener('exit', killOnExit);
    if (child.exitCode === null && child.signalCode === null) {
      child.kill('SIGTERM');
      const timer = setTimeout(() => child.kill('SIGKILL'), 5_000);
      await exited;
      clearTimeout(timer);
    }
    await new Promise<void>((resolve) => log.end(resolve));
  }

  child.stderr?.on('data', (b: Buffer) => log.write(b));
  try {
    const found = await new Promise<{ url: string; username: string; password: string }>((resolve, reject) => {
      let buffered = '';
      let url: string | null = null;
      let creds: { username: string; password: string } | null = null;
      const timer = setTimeout(
        () => reject(new Error(`navcal did not print its URL and first-admin credentials within ${startupTimeoutMs} ms; see ${logPath}`)),
        startupTimeoutMs,
      );
      child.once('exit', (code, signal) => {
        clearTimeout(timer);
        reject(new Error(`navcal exited during startup (code ${code}, signal ${signal}); see ${logPath}`));
      });
      child.stdout?.on('data', (b: Buffer) => {
        log.write(b);
        buffered += b.toString('utf8');
        let nl: number;
        while ((nl = buffered.indexOf('\n')) >= 0) {
          const line = buffered.slice(0, nl);
          buffered = buffered.slice(nl + 1);
          const l = /listening on (http:\/\/\S+)/.exec(line);
          if (l?.[1] !== undefined) url = l[1];
          const c = /username (\S+) password (\S+)/.exec(line);
          if (c?.[1] !== undefined && c[2] !== undefined) creds = { username: c[1], password: c[2] };
          if (url !== null && creds !== null) {
            clearTimeout(timer);
            resolve({ url, ...creds });
          }
        }
      });
    });
    return { ...found, dataDir, logPath, stop };
  } catch (e) {
    await stop();
    throw e;
  }
}

export function removeDataDir(dir: string): void {
  rmSync(dir, { recursive: true, force: true });
}

/**
 * The Playwright `test` with a `navcal` fixture: a fresh server per test, its
 * log attached to the report, its data directory removed unless the test failed.
 */
export function navcalTest(opts: StartOptions = {}) {
  return base.extend<{ navcal: NavcalServer }>({
    navcal: async ({}, use, testInfo) => {
      const server = await startNavcal(testInfo.outputPath('navcal-server.log'), opts);
      try {
        await use(server);
      } finally {
        await server.stop();
        await testInfo.attach('navcal-server.log', { path: server.logPath, contentType: 'text/plain' });
        // Keep the data (database, raw record) of a failed run for inspection.
        if (testInfo.status === testInfo.expectedStatus) removeDataDir(server.dataDir);
        else console.log(`navcal data directory kept: ${server.dataDir}`);
      }
    },
  });
}
