// A scale-factor calibration on the virtual station, driven through the UI:
// sign in, start the job, watch it progress live, read the results.
import { expect } from '@playwright/test';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { navcalTest } from './navcal-server';

const here = path.dirname(fileURLToPath(import.meta.url));

const test = navcalTest();

const FINISHED = ['done', 'in_review', 'approved', 'issued', 'failed', 'cancelled', 'interrupted'];

test('scale-factor job on virtual-1: live progress, then K error per axis with U', async ({ navcal, page }) => {
  await page.goto(navcal.url);

  await test.step('sign in with the first admin', async () => {
    await page.getByLabel('Username').fill(navcal.username);
    await page.getByLabel('Password').fill(navcal.password);
    await page.getByRole('button', { name: 'Sign in' }).click();
    await expect(page.getByTestId('current-user')).toContainText(navcal.username);
  });

  await test.step('see station virtual-1', async () => {
    const station = page.getByTestId('station-virtual-1');
    await expect(station).toBeVisible();
    await expect(station).toContainText('virtual-1');
  });

  const jobId = await test.step('start a scale-factor job at 10, 50, 200 °/s', async () => {
    await page.getByLabel('Station', { exact: true }).selectOption('virtual-1');
    await page.getByLabel('Rates (°/s)', { exact: true }).fill('10, 50, 200');
    await page.getByRole('button', { name: 'Start job' }).click();
    await expect(page).toHaveURL(/#\/jobs\/\d+$/);
    return Number(/#\/jobs\/(\d+)$/.exec(page.url())?.[1]);
  });
  expect(jobId).toBeGreaterThan(0);
  await expect(page.getByRole('heading', { name: `Job #${jobId}` })).toBeVisible();

  const outcome = await test.step('watch the progress bar until the job finishes', async () => {
    // Sample the bar on every frame in the page, so short-lived progress values
    // between WebSocket updates are not missed by a coarser poll from here.
    const handle = await page.waitForFunction(
      (finished: string[]) => {
        const w = window as unknown as { __maxProgressBeforeEnd?: number };
        const bar = document.querySelector('[data-testid="job-progress"]');
        const badge = document.querySelector('[data-testid="job-state"]');
        if (!bar || !badge) return false;
        const state = badge.getAttribute('data-state') ?? '';
        const p = Number(bar.getAttribute('data-progress'));
        if (!finished.includes(state)) {
          if (Number.isFinite(p)) w.__maxProgressBeforeEnd = Math.max(w.__maxProgressBeforeEnd ?? 0, p);
          return false;
        }
        const message = document.querySelector('[data-testid="job-message"]')?.textContent ?? '';
        return { state, maxProgressBeforeEnd: w.__maxProgressBeforeEnd ?? 0, message };
      },
      FINISHED,
      { polling: 'raf', timeout: 200_000 },
    );
    return (await handle.jsonValue()) as { state: string; maxProgressBeforeEnd: number; message: string };
  });

  expect(outcome.state, `job ended "${outcome.state}": ${outcome.message}`).toBe('done');
  expect(outcome.maxProgressBeforeEnd, 'the progress bar moved above 0 before the job was done').toBeGreaterThan(0);
  const samples = Number(await page.getByTestId('live-samples').getAttribute('data-sample-count').catch(() => '0'));
  test.info().annotations.push({ type: 'live samples seen', description: String(samples) });

  await test.step('results: K_error_ppm for x, y, z with finite values and U', async () => {
    const table = page.getByTestId('results-table');
    await expect(table).toBeVisible();
    for (const axis of ['x', 'y', 'z']) {
      const row = table.locator(`tr[data-testid="result-row"][data-quantity="K_error_ppm"][data-axis="${axis}"]`);
      await expect(row, `a K_error_ppm row for axis ${axis}`).toHaveCount(1);
      const value = Number(await row.locator('[data-col="value"]').innerText());
      const U = Number(await row.locator('[data-col="U"]').innerText());
      expect(Number.isFinite(value), `K_error_ppm ${axis} value is a finite number`).toBe(true);
      expect(Number.isFinite(U) && U > 0, `K_error_ppm ${axis} has a positive finite U`).toBe(true);
      await expect(row.locator('[data-col="unit"]')).toHaveText('ppm');
    }
  });

  await test.step('the raw record downloads in the analyze-imu layout', async () => {
    const link = page.getByTestId('record-download');
    await expect(link).toBeVisible();
    const href = await link.getAttribute('href');
    expect(href).toBe(`/api/v1/jobs/${jobId}/record.csv`);
    const resp = await page.request.get(new URL(href ?? '', navcal.url).toString());
    expect(resp.status()).toBe(200);
    const text = await resp.text();
    const lines = text.trimEnd().split('\n');
    expect(lines[0]).toBe(
      'time_s,step,test,orientation,heading_deg,rate_dps,gyro_x_dps,gyro_y_dps,gyro_z_dps,accel_x_mps2,accel_y_mps2,accel_z_mps2',
    );
    expect(lines.length, 'one row per recorded sample in the step windows').toBeGreaterThan(1000);
  });

  await page.screenshot({ path: path.join(here, 'test-results', 'scale-factor-job.png'), fullPage: true });
});
