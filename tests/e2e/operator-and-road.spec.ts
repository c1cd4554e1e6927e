// The operator's work in the browser: the appearance checklist answered in
// place on the job page (one line failed with a remark), the two logs of a
// road test uploaded from files, and the job's plan. The results are the
// checklist's pass/fail rows and the road test's position deviation.
import { expect } from '@playwright/test';
import { navcalTest } from './navcal-server';

const test = navcalTest();

/** A straight 10 m/s drive north-east, 10 Hz, as navcal CSV (the reference) and $GPFPD (the terminal, 0.5 m north). */
function roadLogs(epochs: number): { reference: string; terminal: string } {
  const R = 6378137;
  const lat0 = 39.9, lon0 = 116.3;
  let reference = 'gps_week,gps_tow_s,lat_deg,lon_deg,height_m,ve_mps,vn_mps,vu_mps,heading_deg,pitch_deg,roll_deg\n';
  let terminal = '';
  for (let i = 0; i < epochs; i++) {
    const t = 100000 + i * 0.1;
    const heading = 45 + 20 * Math.sin(i * 0.1 / 20);
    const h = (heading * Math.PI) / 180;
    // Position by integrating the velocity (small steps; flat earth over a few km is enough here).
    const s = i * 0.1 * 10;
    const e = s * Math.sin(h), n = s * Math.cos(h);
    const lat = lat0 + ((n / R) * 180) / Math.PI;
    const lon = lon0 + ((e / (R * Math.cos((lat0 * Math.PI) / 180))) * 180) / Math.PI;
    const ve = 10 * Math.sin(h), vn = 10 * Math.cos(h);
    reference += `2345,${t.toFixed(3)},${lat.toFixed(9)},${lon.toFixed(9)},50.0000,${ve.toFixed(4)},${vn.toFixed(4)},0.0000,${heading.toFixed(7)},0.0000000,0.0000000\n`;
    const latT = lat + ((0.5 / R) * 180) / Math.PI;
    const body = `GPFPD,2345,${t.toFixed(3)},${heading.toFixed(3)},0.000,0.000,${latT.toFixed(8)},${lon.toFixed(8)},50.00,${ve.toFixed(3)},${vn.toFixed(3)},0.000,0.000,10,10,05`;
    let x = 0;
    for (const c of body) x ^= c.charCodeAt(0);
    terminal += `$${body}*${x.toString(16).toUpperCase().padStart(2, '0')}\r\n`;
  }
  return { reference, terminal };
}

test('checklist answered in the page, road logs uploaded, results shown', async ({ navcal, page }) => {
  await page.goto(navcal.url);
  await page.getByLabel('Username').fill(navcal.username);
  await page.getByLabel('Password').fill(navcal.password);
  await page.getByRole('button', { name: 'Sign in' }).click();
  await expect(page.getByTestId('current-user')).toContainText(navcal.username);

  // The job as a LIMS would create it (the form starts single items or whole kinds).
  const jobId = await page.evaluate(async () => {
    const me = (await (await fetch('/api/v1/auth/me')).json()) as { csrf_token: string };
    const r = await fetch('/api/v1/jobs', {
      method: 'POST',
      headers: { 'Content-Type': 'application/json', 'X-CSRF-Token': me.csrf_token },
      body: JSON.stringify({ station: 'virtual-1', items: ['appearance', 'position'], params: { position: { method: 'road' } } }),
    });
    return ((await r.json()) as { id: number }).id;
  });
  await page.goto(`${navcal.url}/#/jobs/${jobId}`);
  await expect(page.getByRole('heading', { name: `Job #${jobId}` })).toBeVisible();
  await expect(page.getByTestId('plan-item')).toHaveCount(2);
  await expect(page.locator('[data-testid="plan-item"][data-item="appearance"]')).toHaveAttribute('data-state', 'running');

  await test.step('answer the six checklist lines, failing the label with a remark', async () => {
    for (let k = 0; k < 6; k++) {
      const prompt = page.getByTestId('prompt').first();
      await expect(prompt).toBeVisible();
      const id = (await prompt.getAttribute('data-prompt-id')) ?? '';
      if (id === 'appearance.label') {
        await prompt.getByLabel('Remark').fill('label unreadable');
        await prompt.getByRole('button', { name: 'fail' }).click();
      } else {
        await prompt.getByRole('button', { name: 'pass' }).click();
      }
      await expect(page.locator(`[data-testid="prompt-answered"][data-prompt-id="${id}"]`)).toHaveCount(1);
    }
  });

  await test.step('upload the reference and the terminal log', async () => {
    const logs = roadLogs(1300);
    await expect(page.getByTestId('road-uploads')).toBeVisible();
    await page.getByLabel('Reference log').setInputFiles({ name: 'reference.csv', mimeType: 'text/csv', buffer: Buffer.from(logs.reference) });
    await expect(page.getByTestId('road-upload-reference')).toContainText('1300 epochs');
    await page.getByLabel('Terminal log').setInputFiles({ name: 'terminal.log', mimeType: 'text/plain', buffer: Buffer.from(logs.terminal) });
    await expect(page.getByTestId('road-upload-terminal')).toContainText('gpfpd');
  });

  await expect(page.getByTestId('job-state')).toHaveAttribute('data-state', 'done', { timeout: 60_000 });
  const table = page.getByTestId('results-table');
  await expect(table).toBeVisible();
  const label = table.locator('tr[data-testid="result-row"][data-quantity="pass"][data-axis="label"]');
  await expect(label.locator('[data-col="value"]')).toHaveAttribute('data-raw', '0');
  const pos = table.locator('tr[data-testid="result-row"][data-quantity="deviation_m"][data-axis="3d"]');
  await expect(pos).toHaveCount(1);
  const value = Number(await pos.locator('[data-col="value"]').innerText());
  expect(Math.abs(value - 0.5), `position deviation ${value} m against the 0.5 m offset`).toBeLessThan(0.01);
  await expect(page.locator('[data-testid="plan-item"][data-state="done"]')).toHaveCount(2);
});
