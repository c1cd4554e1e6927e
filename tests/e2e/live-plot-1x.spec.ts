// The job page's live plot on a station at 1× real time, as real hardware runs.
// Regression: the page re-derived its sample store on every progress event, so
// it unsubscribed and resubscribed the `samples` topic several times a second
// (54 subscribe messages in 8 s) and each time started an empty window; the plot
// never held more than two samples although ten a second arrived.
import { expect, type WebSocket } from '@playwright/test';
import { navcalTest } from './navcal-server';

const test = navcalTest({ virtualSpeed: 1 });

interface Frames {
  subscribes: string[][];
  samplesFor: Map<number, number>;
}

function watchSocket(ws: WebSocket, frames: Frames): void {
  ws.on('framesent', (f) => {
    if (typeof f.payload !== 'string') return;
    const m = JSON.parse(f.payload) as { type?: string; topics?: string[] };
    if (m.type === 'subscribe') frames.subscribes.push(m.topics ?? []);
  });
  ws.on('framereceived', (f) => {
    if (typeof f.payload !== 'string') return;
    const m = JSON.parse(f.payload) as { type?: string; job_id?: number };
    if (m.type === 'sample' && typeof m.job_id === 'number')
      frames.samplesFor.set(m.job_id, (frames.samplesFor.get(m.job_id) ?? 0) + 1);
  });
}

test('live plot at 1× real time keeps every sample it receives and subscribes once', async ({ navcal, page }) => {
  const frames: Frames = { subscribes: [], samplesFor: new Map() };
  page.on('websocket', (ws) => watchSocket(ws, frames));
  await page.goto(navcal.url);
  await page.getByLabel('Username').fill(navcal.username);
  await page.getByLabel('Password').fill(navcal.password);
  await page.getByRole('button', { name: 'Sign in' }).click();
  await expect(page.getByTestId('current-user')).toContainText(navcal.username);

  await page.getByLabel('Station', { exact: true }).selectOption('virtual-1');
  await page.getByLabel('Rates (°/s)', { exact: true }).fill('10, 50');
  await page.getByRole('button', { name: 'Start job' }).click();
  await expect(page).toHaveURL(/#\/jobs\/\d+$/);
  const jobId = Number(/#\/jobs\/(\d+)$/.exec(page.url())?.[1]);
  expect(jobId).toBeGreaterThan(0);

  const chart = page.getByTestId('live-chart');
  await expect(chart).toBeVisible();
  const subscribesBefore = frames.subscribes.length;
  const plotted = async (): Promise<number> => Number(await chart.getAttribute('data-plotted-points'));

  // The server sends about ten samples a second; 15 s of them must all be in the plot.
  await page.waitForTimeout(15_000);
  const received = frames.samplesFor.get(jobId) ?? 0;
  const drawn = await plotted();
  test.info().annotations.push({ type: 'samples received / plotted in 15 s', description: `${received} / ${drawn}` });
  expect(received, 'the server streamed live samples of the job at 1×').toBeGreaterThan(60);
  // The window spans 60 s of device time, so at 1× nothing has scrolled out yet:
  // every sample received since the page subscribed is drawn (the first may
  // arrive before the chart mounted).
  expect(drawn, `plotted ${drawn} of ${received} received`).toBeGreaterThanOrEqual(received - 3);
  expect(Number(await page.getByTestId('live-samples').getAttribute('data-sample-count'))).toBeGreaterThanOrEqual(received - 3);

  // Watching the job subscribes to samples once, and progress events do not
  // make the page subscribe again.
  const during = frames.subscribes.slice(subscribesBefore);
  expect(during.length, `subscribe messages while watching: ${JSON.stringify(during)}`).toBeLessThanOrEqual(1);
  expect(frames.subscribes.filter((t) => t.includes('samples')).length).toBe(1);

  // Leave the station free: cancel the job, and the plot's topic is released.
  await page.getByRole('button', { name: 'Cancel job' }).click();
  await expect(page.getByTestId('job-state')).toHaveAttribute('data-state', 'cancelled', { timeout: 20_000 });
  await expect.poll(() => frames.subscribes.at(-1)?.includes('samples') ?? true).toBe(false);
});
