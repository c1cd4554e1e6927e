openapi: 3.1.0
info:
  title: navcal
  version: 0.1.0
  summary: Calibration-lab service for GNSS/INS integrated navigation terminals.
  description: |
    REST API of the navcal server. Every path is under `/api/v1`.

    **Errors** are `application/problem+json` (RFC 9457, schema `Problem`): `status`,
    `title`, `detail` (what went wrong and what to do next) and, when one request field
    is at fault, `field` (a JSON pointer into the request body, or the name of the path
    or query parameter).

    **Authentication.** Every route except `GET /health` and `POST /auth/login` needs
    credentials, either
    - a browser session: the `navcal_session` cookie set by `POST /auth/login`
      (HttpOnly, SameSite=Strict, 12 h). Unsafe methods (POST, PUT, PATCH, DELETE) made
      with the cookie must also send `X-CSRF-Token` equal to the `csrf_token` returned by
      login or `GET /auth/me`; or
    - a bearer token (`Authorization: Bearer nvc_…`) created with `navcal token create`
      or `POST /admin/tokens`, for a LIMS or a script. Tokens are stored hashed; the
      plaintext is shown once. A revoked token is refused from the next request on.

    Without credentials the server answers 401 with `WWW-Authenticate: Bearer`.
    Roles are `operator` ⊆ `reviewer` ⊆ `admin`; creating and cancelling jobs needs
    `operator` or above, the `/admin` routes need `admin` (else 403 naming the role).

    **Lists** (`GET /jobs`, `GET /admin/…`) are pages, newest first: `?limit=` (1…500,
    default 50) and `?cursor=` (the `next_cursor` of the page before, null on the last).

    **Webhooks** (see `webhooks` below): an admin registers an `http://` URL with
    `POST /admin/webhooks`; every change of a job's state is POSTed to it, signed as
    Standard Webhooks specifies (`webhook-id`, `webhook-timestamp`,
    `webhook-signature: v1,<base64 HMAC-SHA256 over "{id}.{timestamp}.{body}">`, keyed
    with the base64-decoded part of the `whsec_…` secret shown once at creation).
    Only a 2xx answer counts as delivered; otherwise it is retried immediately, then
    after 5 s, 5 min, 30 min, 2 h, 5 h, 10 h and 10 h (plus up to 10 % jitter), also
    across restarts. Every attempt is listed by `GET /admin/webhooks/{id}/deliveries`.

    **Limits.** Request bodies under `/api` are capped at 1 MiB (413). Request headers
    must arrive within 30 s. Connections are kept alive.

    **WebSocket** `GET /api/v1/ws` (see the `/ws` path): server messages are the
    `ServerMessage` union, client messages the `ClientMessage` union.
  license:
    name: Proprietary
servers:
  - url: /api/v1
security:
  - sessionCookie: []
  - bearerToken: []
tags:
  - name: system
  - name: auth
  - name: stations
  - name: jobs
  - name: registers
  - name: events
  - name: admin
    description: Users, bearer tokens and webhooks; the role `admin` only. Every action is audited.

paths:
  /health:
    get:
      tags: [system]
      operationId: getHealth
      summary: Liveness and version; needs no credentials.
      security: []
      responses:
        '200':
          description: The server is up.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Health'}

  /openapi.yaml:
    get:
      tags: [system]
      operationId: getOpenApi
      summary: This document.
      responses:
        '200':
          description: The OpenAPI 3.1 description of this API.
          content:
            application/yaml:
              schema: {type: string}
        '401': {$ref: '#/components/responses/Unauthorized'}

  /auth/login:
    post:
      tags: [auth]
      operationId: login
      summary: Start a browser session.
      description: |
        On success sets `navcal_session=<random>; HttpOnly; SameSite=Strict; Path=/; Max-Age=43200`.
        Unknown user and wrong password give the same 401. When an `Origin` header is
        sent it must match `Host` (else 403).
      security: []
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/Login'}
      responses:
        '200':
          description: Logged in.
          headers:
            Set-Cookie:
              description: The session cookie.
              schema: {type: string}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Session'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '413': {$ref: '#/components/responses/PayloadTooLarge'}

  /auth/logout:
    post:
      tags: [auth]
      operationId: logout
      summary: End the browser session and clear the cookie.
      parameters:
        - $ref: '#/components/parameters/CsrfToken'
      responses:
        '204':
          description: Logged out; `Set-Cookie` clears `navcal_session`.
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}

  /auth/me:
    get:
      tags: [auth]
      operationId: getMe
      summary: Who the credentials belong to.
      responses:
        '200':
          description: |
            `Session` for a cookie session (with its CSRF token), `TokenIdentity` for a bearer token.
          content:
            application/json:
              schema:
                oneOf:
                  - $ref: '#/components/schemas/Session'
                  - $ref: '#/components/schemas/TokenIdentity'
        '401': {$ref: '#/components/responses/Unauthorized'}

  /stations:
    get:
      tags: [stations]
      operationId: listStations
      summary: Every calibration station and its devices.
      responses:
        '200':
          description: The stations.
          content:
            application/json:
              schema:
                type: object
                required: [stations]
                properties:
                  stations:
                    type: array
                    items: {$ref: '#/components/schemas/Station'}
        '401': {$ref: '#/components/responses/Unauthorized'}

  /stations/{id}:
    get:
      tags: [stations]
      operationId: getStation
      parameters:
        - name: id
          in: path
          required: true
          schema: {type: string}
      responses:
        '200':
          description: The station.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Station'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /customers:
    get:
      tags: [registers]
      operationId: listCustomers
      summary: Customers, newest first, with cursor pagination.
      parameters:
        - name: limit
          in: query
          schema: {type: integer, minimum: 1, maximum: 500, default: 50}
        - name: cursor
          in: query
          schema: {type: string}
      responses:
        '200':
          description: One page.
          content:
            application/json:
              schema:
                type: object
                required: [customers, next_cursor]
                properties:
                  customers:
                    type: array
                    items: {$ref: '#/components/schemas/Customer'}
                  next_cursor: {type: [string, 'null']}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
    post:
      tags: [registers]
      operationId: createCustomer
      summary: Register one (operator or above). A customer (the owner of terminals).
      parameters:
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/CustomerCreate'}
      responses:
        '201':
          description: Registered; `Location` names it.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Customer'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '409': {$ref: '#/components/responses/Conflict'}

  /customers/{id}:
    get:
      tags: [registers]
      operationId: getCustomer
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The entry.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Customer'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}
    patch:
      tags: [registers]
      operationId: updateCustomer
      summary: Update the fields that may change (operator or above); audited.
      parameters:
        - $ref: '#/components/parameters/JobId'
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/CustomerUpdate'}
      responses:
        '200':
          description: The updated entry.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Customer'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}

  /terminals:
    get:
      tags: [registers]
      operationId: listTerminals
      summary: Terminals, newest first, with cursor pagination.
      parameters:
        - name: limit
          in: query
          schema: {type: integer, minimum: 1, maximum: 500, default: 50}
        - name: cursor
          in: query
          schema: {type: string}
      responses:
        '200':
          description: One page.
          content:
            application/json:
              schema:
                type: object
                required: [terminals, next_cursor]
                properties:
                  terminals:
                    type: array
                    items: {$ref: '#/components/schemas/Terminal'}
                  next_cursor: {type: [string, 'null']}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
    post:
      tags: [registers]
      operationId: createTerminal
      summary: Register one (operator or above). A customer's terminal with its specification limits.
      parameters:
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/TerminalCreate'}
      responses:
        '201':
          description: Registered; `Location` names it.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Terminal'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '409': {$ref: '#/components/responses/Conflict'}

  /terminals/{id}:
    get:
      tags: [registers]
      operationId: getTerminal
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The entry.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Terminal'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}
    patch:
      tags: [registers]
      operationId: updateTerminal
      summary: Update the fields that may change (operator or above); audited.
      parameters:
        - $ref: '#/components/parameters/JobId'
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/TerminalUpdate'}
      responses:
        '200':
          description: The updated entry.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Terminal'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}

  /standards:
    get:
      tags: [registers]
      operationId: listStandards
      summary: Standards, newest first, with cursor pagination.
      parameters:
        - name: limit
          in: query
          schema: {type: integer, minimum: 1, maximum: 500, default: 50}
        - name: cursor
          in: query
          schema: {type: string}
      responses:
        '200':
          description: One page.
          content:
            application/json:
              schema:
                type: object
                required: [standards, next_cursor]
                properties:
                  standards:
                    type: array
                    items: {$ref: '#/components/schemas/Standard'}
                  next_cursor: {type: [string, 'null']}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
    post:
      tags: [registers]
      operationId: createStandard
      summary: Register one (admin or above). A measurement standard of a station; a station starts no job while one of its standards is past due.
      parameters:
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/StandardCreate'}
      responses:
        '201':
          description: Registered; `Location` names it.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Standard'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '409': {$ref: '#/components/responses/Conflict'}

  /standards/{id}:
    get:
      tags: [registers]
      operationId: getStandard
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The entry.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Standard'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}
    patch:
      tags: [registers]
      operationId: updateStandard
      summary: Update the fields that may change (admin or above); audited.
      parameters:
        - $ref: '#/components/parameters/JobId'
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/StandardUpdate'}
      responses:
        '200':
          description: The updated entry.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Standard'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}

  /jobs:
    get:
      tags: [jobs]
      operationId: listJobs
      summary: Jobs, newest first, with cursor pagination.
      parameters:
        - name: limit
          in: query
          schema: {type: integer, minimum: 1, maximum: 500, default: 50}
        - name: cursor
          in: query
          description: The `next_cursor` of the previous page; omit for the first page.
          schema: {type: string}
      responses:
        '200':
          description: One page of jobs.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/JobPage'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
    post:
      tags: [jobs]
      operationId: createJob
      summary: Queue a calibration job on a station (operator or above).
      description: |
        With `Idempotency-Key`, a repeat of the same key with the same body within 24 h
        replays the first response (same status, body and `Location`, plus
        `Idempotency-Replayed: true`); the same key with a different body is refused
        with 422, and a repeat while the first is still being handled with 409. Keys are
        per credential (user or token) and kept in the database, so a replay works after
        a restart too; at most 10,000 are kept, the oldest forgotten first. A 5xx answer
        is not kept: retry it with the same key.

        A job whose items need a device the station does not have (a station without
        a simulator asked for `velocity`, or without a turntable for `bias`) is refused
        with 400, `field` `/items`, and a detail naming each such item and what it lacks.
        Position and attitude by the road method need no device of the station.
      parameters:
        - $ref: '#/components/parameters/CsrfToken'
        - name: Idempotency-Key
          in: header
          required: false
          schema: {type: string, minLength: 1, maxLength: 200}
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/JobCreate'}
      responses:
        '201':
          description: Queued.
          headers:
            Location:
              description: /api/v1/jobs/{id}
              schema: {type: string}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Job'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}
        '413': {$ref: '#/components/responses/PayloadTooLarge'}
        '422': {$ref: '#/components/responses/Unprocessable'}

  /jobs/{id}:
    get:
      tags: [jobs]
      operationId: getJob
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The job.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Job'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /jobs/{id}/results:
    get:
      tags: [jobs]
      operationId: getJobResults
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The results recorded so far.
          content:
            application/json:
              schema:
                type: object
                required: [results]
                properties:
                  results:
                    type: array
                    items: {$ref: '#/components/schemas/Result'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /jobs/{id}/record.csv:
    get:
      tags: [jobs]
      operationId: getJobRecord
      summary: The job's raw turntable record, in the layout `navcal analyze imu` reads.
      description: |
        Columns time_s, step, test, orientation, heading_deg, rate_dps, gyro_x_dps,
        gyro_y_dps, gyro_z_dps, accel_x_mps2, accel_y_mps2, accel_z_mps2; one row per
        terminal sample inside a procedure step's recording window. Numbers are in
        their shortest exact form.
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The record (CSV with a header row).
          content:
            text/csv:
              schema: {type: string}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /jobs/{id}/steps:
    get:
      tags: [jobs]
      operationId: getJobSteps
      summary: The steps of the job's record, as tagged intervals of device time.
      description: |
        One entry per step a procedure recorded, in order. `run` counts the steps of
        one item and kind (1, 2, …). Steps are written when they complete, so each
        listed step is `done`.
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The steps.
          content:
            application/json:
              schema:
                type: object
                required: [job_id, steps]
                properties:
                  job_id: {type: integer, format: int64}
                  steps:
                    type: array
                    items: {$ref: '#/components/schemas/Step'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /jobs/{id}/prompts:
    get:
      tags: [jobs]
      operationId: getJobPrompts
      summary: The prompts the job has put to the operator, in the order asked.
      description: |
        A job waits in `awaiting_operator` while one of its prompts is open; each
        prompt is also sent as a WebSocket `prompt` message (topic `jobs`). The
        appearance item (§7.2.1) asks its checklist this way; a virtual station
        re-mounts the terminal by itself, a person always answers the checklist.
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The prompts.
          content:
            application/json:
              schema:
                type: object
                required: [job_id, prompts]
                properties:
                  job_id: {type: integer, format: int64}
                  prompts:
                    type: array
                    items: {$ref: '#/components/schemas/Prompt'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /jobs/{id}/prompts/{pid}:
    post:
      tags: [jobs]
      operationId: answerJobPrompt
      summary: Answers an open prompt; the job runs on (role operator or above).
      description: |
        The answer must be one of the prompt's `choices`. An answer is final: a
        second answer is refused with 409. The answer and remark go on the job's
        `operator` stream and are audited.
      parameters:
        - $ref: '#/components/parameters/JobId'
        - name: pid
          in: path
          required: true
          description: The prompt's id, e.g. `appearance.case`.
          schema: {type: string}
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [answer]
              properties:
                answer: {type: string, description: One of the prompt's choices.}
                remark: {type: string, maxLength: 2000}
      responses:
        '200':
          description: The answered prompt.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Prompt'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}

  /jobs/{id}/streams:
    get:
      tags: [jobs]
      operationId: getJobStreams
      summary: The raw streams of the job's record, each with its sample count and SHA-256.
      description: |
        `sha256` covers the stream's blocks in the layout of `record_sha256` (the
        hash every result carries as `record_hash`), restricted to that stream.
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The streams.
          content:
            application/json:
              schema:
                type: object
                required: [job_id, record_sha256, streams]
                properties:
                  job_id: {type: integer, format: int64}
                  record_sha256: {type: string}
                  streams:
                    type: array
                    items:
                      type: object
                      required: [name, kind, count, sha256]
                      properties:
                        name: {type: string, examples: [terminal.imu]}
                        kind:
                          type: string
                          enum: [imu, nav, events]
                          description: 'What the stream holds: IMU samples, navigation epochs (position, velocity, attitude, solution) or events (JSON).'
                        count: {type: integer, format: int64}
                        sha256: {type: string}
                        csv: {type: string, description: 'The file name under /streams/ to download it as CSV.'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /jobs/{id}/streams/{file}:
    get:
      tags: [jobs]
      operationId: getJobStreamCsv
      summary: One raw stream as CSV (`terminal.imu.csv`), optionally cut to a device-time window.
      description: |
        `terminal.imu.csv` is in the layout `navcal analyze imu` reads (as record.csv):
        the samples inside the record's steps. Every navigation stream
        (`terminal.nav.csv`, `simulator.truth.csv`, `simulator.gnss.csv` (the
        fixes fed to the terminal), `road.reference.csv`, `road.terminal.csv`)
        is navcal CSV (what `navcal analyze nav|outage|road` reads); the event
        streams (`operator`, `environment`, `uploads`) are `t_ns,event` rows. 404 names the
        streams the job has.
      parameters:
        - $ref: '#/components/parameters/JobId'
        - name: file
          in: path
          required: true
          schema: {type: string, examples: [terminal.imu.csv]}
        - name: from_ns
          in: query
          required: false
          description: First device time tag included, ns since the GPS epoch.
          schema: {type: integer, format: int64}
        - name: to_ns
          in: query
          required: false
          description: Last device time tag included, ns since the GPS epoch.
          schema: {type: integer, format: int64}
      responses:
        '200':
          description: The stream (CSV with a header row).
          content:
            text/csv:
              schema: {type: string}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /jobs/{id}/environment:
    post:
      tags: [jobs]
      operationId: enterJobEnvironment
      summary: Enters an environment reading for the job (role operator or above).
      description: |
        For a station without a sensor, or to end a hold: the reading goes on the
        job's `environment` stream (with who entered it) and the audit log; a
        job holding for its environment continues once the latest reading is
        within (20 ± 3) °C and 30–85 % RH. 409 once the job has finished acquiring.
      parameters:
        - $ref: '#/components/parameters/JobId'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [temperature_c, humidity_pct]
              properties:
                temperature_c: {type: number, minimum: -40, maximum: 85}
                humidity_pct: {type: number, minimum: 0, maximum: 100}
      responses:
        '201':
          description: The reading as recorded.
          content:
            application/json:
              schema:
                type: object
                required: [job_id, temperature_c, humidity_pct, within]
                properties:
                  job_id: {type: integer, format: int64}
                  temperature_c: {type: number}
                  humidity_pct: {type: number}
                  within: {type: boolean, description: Whether it is within the station's limits.}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}

  /jobs/{id}/uploads/{log}:
    post:
      tags: [jobs]
      operationId: uploadRoadLog
      summary: Uploads one log of a road test (role operator or above).
      description: |
        The raw log is the body (any content type), up to `navcal serve
        --max-upload-mb` (default 256 MiB; 413 beyond, before the body is read
        when its length is given). The format is detected ($GPFPD, NMEA,
        NovAtel #INSPVAXA/#BESTPOSA, sbgCenter export, navcal CSV) or named with
        `format`. The epochs go on the record as the stream `road.reference` or
        `road.terminal`; the size, the SHA-256 of the bytes as received, the
        format and the rejected lines go on the `uploads` stream and the audit
        log. Allowed while the job is queued, running, awaiting the operator or
        interrupted; a job waits in `awaiting_operator` until both logs are there.
        An sbgCenter export carries no GPS week: it takes the other log's (upload
        that first) or `gps_week`.
      parameters:
        - $ref: '#/components/parameters/JobId'
        - name: log
          in: path
          required: true
          schema: {type: string, enum: [reference, terminal]}
        - name: format
          in: query
          required: false
          schema: {type: string, enum: [auto, gpfpd, inspvax, sbg, nmea, csv], default: auto}
        - name: gps_week
          in: query
          required: false
          description: The GPS week of an sbgCenter export.
          schema: {type: integer, minimum: 0, maximum: 9999}
      requestBody:
        required: true
        content:
          application/octet-stream:
            schema: {type: string, format: binary}
      responses:
        '201':
          description: The log as stored.
          content:
            application/json:
              schema:
                type: object
                required: [job_id, log, stream, bytes, sha256, format, epochs, rejected_lines, t_first_ns, t_last_ns]
                properties:
                  job_id: {type: integer, format: int64}
                  log: {type: string, enum: [reference, terminal]}
                  stream: {type: string, examples: [road.terminal]}
                  bytes: {type: integer, format: int64}
                  sha256: {type: string}
                  format: {type: string}
                  epochs: {type: integer, format: int64}
                  rejected_lines: {type: integer, format: int64}
                  first_rejection: {type: string}
                  sbg_week:
                    type: object
                    properties:
                      gps_week: {type: integer}
                      from: {type: string}
                  t_first_ns: {type: integer, format: int64}
                  t_last_ns: {type: integer, format: int64}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}
        '413': {$ref: '#/components/responses/PayloadTooLarge'}

  /jobs/{id}/cancel:
    post:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a queued or running job (operator or above).
      parameters:
        - $ref: '#/components/parameters/JobId'
        - $ref: '#/components/parameters/CsrfToken'
      responses:
        '200':
          description: The job after cancelling.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Job'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}

  /ws:
    get:
      tags: [events]
      operationId: openEvents
      summary: WebSocket of job, station and sample events.
      description: |
        Upgrade with the session cookie or a bearer token; when `Origin` is sent it
        must match `Host` (else 403 before the upgrade).

        On connect the server sends `HelloMessage`. The default subscription is
        `jobs` and `stations`; a `SubscribeMessage` replaces it and is answered by a
        `ResultMessage` with the same `id`. Topics: `jobs` → `job.updated` and `prompt`,
        `stations` → `station.updated`, `samples` → `sample` (decimated live samples).

        **Slow clients.** Each connection has a write queue of at most 1024 messages.
        When it is full the oldest queued `sample` messages are dropped first (samples
        are a live view, the record is in the database); if the queue is still full of
        other messages the server closes the connection with status 1008 (policy
        violation); the client should reconnect and re-read state over REST.
        The server pings idle connections and closes them with a close frame on
        shutdown (1001 going away).
      responses:
        '101':
          description: Switching to the WebSocket protocol.
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}

  /admin/users:
    get:
      tags: [admin]
      operationId: listUsers
      summary: Users, newest first (never a password or its hash).
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: One page of users.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/AdminUserPage'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
    post:
      tags: [admin]
      operationId: createUser
      summary: Add a user who logs in with a password.
      parameters:
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/UserCreate'}
      responses:
        '201':
          description: Created.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/AdminUser'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '409':
          description: The username is taken (`field` is `/username`).
          content:
            application/problem+json:
              schema: {$ref: '#/components/schemas/Problem'}
        '413': {$ref: '#/components/responses/PayloadTooLarge'}

  /admin/users/{id}/revoke:
    post:
      tags: [admin]
      operationId: revokeUser
      summary: Revoke a user; their sessions end at once and they can no longer log in.
      description: |
        The user stays on record (and in the audit log). Refused with 409 for a user
        already revoked, for yourself, and for the last admin user who is not revoked
        (create another admin first).
      parameters:
        - $ref: '#/components/parameters/ResourceId'
        - $ref: '#/components/parameters/CsrfToken'
      responses:
        '200':
          description: The user, revoked.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/AdminUser'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}

  /admin/tokens:
    get:
      tags: [admin]
      operationId: listTokens
      summary: Bearer tokens, newest first (never the token or its hash).
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: One page of tokens.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/AdminTokenPage'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
    post:
      tags: [admin]
      operationId: createToken
      summary: Create a bearer token for a LIMS or a script; the token is in the answer only.
      parameters:
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/TokenCreate'}
      responses:
        '201':
          description: Created; `secret` is the token, shown this once (only its hash is stored).
          content:
            application/json:
              schema: {$ref: '#/components/schemas/CreatedToken'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '413': {$ref: '#/components/responses/PayloadTooLarge'}

  /admin/tokens/{id}/revoke:
    post:
      tags: [admin]
      operationId: revokeToken
      summary: Revoke a token; it is refused from the next request on.
      parameters:
        - $ref: '#/components/parameters/ResourceId'
        - $ref: '#/components/parameters/CsrfToken'
      responses:
        '200':
          description: The token, revoked.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/AdminToken'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}

  /admin/webhooks:
    get:
      tags: [admin]
      operationId: listWebhooks
      summary: Webhooks, newest first (never their secrets).
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: One page of webhooks.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/WebhookPage'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
    post:
      tags: [admin]
      operationId: createWebhook
      summary: Register a URL that receives events; the signing secret is in the answer only.
      description: |
        Only `http://` URLs: this build has no TLS library, so an `https://` URL is
        refused with 400 (use a receiver on a network you trust, or an http proxy that
        forwards to https). The messages are described under `webhooks` in this document.
      parameters:
        - $ref: '#/components/parameters/CsrfToken'
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/WebhookCreate'}
      responses:
        '201':
          description: Created; `secret` signs every message to it, shown this once.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/CreatedWebhook'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '413': {$ref: '#/components/responses/PayloadTooLarge'}

  /admin/webhooks/{id}/revoke:
    post:
      tags: [admin]
      operationId: revokeWebhook
      summary: Revoke a webhook; nothing more is sent to it and its pending deliveries are cancelled.
      parameters:
        - $ref: '#/components/parameters/ResourceId'
        - $ref: '#/components/parameters/CsrfToken'
      responses:
        '200':
          description: The webhook, revoked.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Webhook'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}

  /admin/webhooks/{id}/deliveries:
    get:
      tags: [admin]
      operationId: listWebhookDeliveries
      summary: Every delivery attempt to the webhook, newest first.
      parameters:
        - $ref: '#/components/parameters/ResourceId'
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: One page of attempts.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/DeliveryPage'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '404': {$ref: '#/components/responses/NotFound'}

webhooks:
  jobStateChanged:
    post:
      tags: [admin]
      operationId: jobStateChanged
      summary: A job entered another state (sent to every webhook receiving job.state_changed).
      description: |
        Sent when a job is first seen (created, or its first change after a server
        start: then `previous_state` is null) and whenever its `state` changes; progress
        alone sends nothing. Verify before trusting the body: recompute
        `HMAC-SHA256(base64decode(secret without "whsec_"), webhook-id + "." +
        webhook-timestamp + "." + raw body)`, compare its base64 with the part after
        `v1,` in constant time, and refuse timestamps far from now (e.g. ±5 min).
        `webhook-id` is the same on every attempt: use it to process a message once.
        Answer 2xx within 15 s; anything else is retried.
      parameters:
        - name: webhook-id
          in: header
          required: true
          description: The event's id, `job-<id>-rev-<revision>-state_changed`.
          schema: {type: string}
        - name: webhook-timestamp
          in: header
          required: true
          description: The attempt's time, Unix seconds (new on each attempt).
          schema: {type: integer}
        - name: webhook-signature
          in: header
          required: true
          description: '`v1,` followed by the base64 of the HMAC-SHA256.'
          schema: {type: string}
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/JobStateChangedEvent'}
      responses:
        '200':
          description: Any 2xx status counts as delivered.

components:
  securitySchemes:
    sessionCookie:
      type: apiKey
      in: cookie
      name: navcal_session
    bearerToken:
      type: http
      scheme: bearer
      bearerFormat: nvc_ followed by 43 base64url characters (32 random bytes)

  parameters:
    ResourceId:
      name: id
      in: path
      required: true
      description: A positive integer.
      schema: {type: integer, format: int64, minimum: 1}
    Limit:
      name: limit
      in: query
      schema: {type: integer, minimum: 1, maximum: 500, default: 50}
    Cursor:
      name: cursor
      in: query
      description: The `next_cursor` of the previous page; omit for the first page.
      schema: {type: string}
    JobId:
      name: id
      in: path
      required: true
      description: A positive integer.
      schema: {type: integer, format: int64, minimum: 1}
    CsrfToken:
      name: X-CSRF-Token
      in: header
      required: false
      description: Required with cookie sessions for unsafe methods; the session's `csrf_token`.
      schema: {type: string}

  responses:
    BadRequest:
      description: The request is malformed or a field is invalid (`field` names it).
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    Unauthorized:
      description: No valid credentials.
      headers:
        WWW-Authenticate:
          schema: {type: string, const: Bearer}
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    Forbidden:
      description: Role too low (the detail names the role needed), CSRF token missing or wrong, or Origin does not match Host.
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    NotFound:
      description: No such resource (or route).
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    Conflict:
      description: The resource is in a state that does not allow this (already revoked, the last admin, yourself, a request still running).
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    PayloadTooLarge:
      description: The body is over 1 MiB.
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    Unprocessable:
      description: The Idempotency-Key was used before with a different body.
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}

  schemas:
    Problem:
      type: object
      description: RFC 9457 problem details.
      required: [type, title, status]
      properties:
        type:
          type: string
          description: A URI reference identifying the problem type; `about:blank` when the status says it all.
          default: about:blank
        title: {type: string, description: Short summary of the problem type.}
        status: {type: integer, minimum: 400, maximum: 599}
        detail: {type: string, description: What went wrong in this case and what to do next.}
        instance: {type: string, description: The request path.}
        field:
          type: string
          description: The request field at fault, as a JSON pointer into the body (`/params/rates_dps/3`) or the name of a path or query parameter.

    Health:
      type: object
      required: [status, version]
      properties:
        status: {type: string, const: ok}
        version: {type: string, examples: ['0.1.0']}

    Role:
      type: string
      enum: [operator, reviewer, admin]

    Login:
      type: object
      required: [username, password]
      additionalProperties: false
      properties:
        username: {type: string, minLength: 1}
        password: {type: string, minLength: 1, format: password}

    User:
      type: object
      required: [username, role]
      properties:
        username: {type: string}
        role: {$ref: '#/components/schemas/Role'}

    Session:
      type: object
      required: [user, csrf_token]
      properties:
        user: {$ref: '#/components/schemas/User'}
        csrf_token: {type: string, description: Send as `X-CSRF-Token` on unsafe requests.}

    TokenIdentity:
      type: object
      required: [token]
      properties:
        token:
          type: object
          required: [name, role]
          properties:
            name: {type: string}
            role: {$ref: '#/components/schemas/Role'}

    AdminUser:
      type: object
      required: [id, username, role, created_at, revoked, revoked_at]
      properties:
        id: {type: integer, format: int64}
        username: {type: string}
        role: {$ref: '#/components/schemas/Role'}
        created_at: {type: [string, 'null'], format: date-time}
        revoked: {type: boolean}
        revoked_at: {type: [string, 'null'], format: date-time, description: null while not revoked.}

    UserCreate:
      type: object
      required: [username, password, role]
      additionalProperties: false
      properties:
        username: {type: string, minLength: 1, maxLength: 64, pattern: '^[A-Za-z0-9._-]+$'}
        password:
          type: string
          minLength: 12
          maxLength: 1024
          format: password
          description: Not the username. Stored as an Argon2id hash only.
        role: {$ref: '#/components/schemas/Role'}

    AdminUserPage:
      type: object
      required: [users, next_cursor]
      properties:
        users:
          type: array
          items: {$ref: '#/components/schemas/AdminUser'}
        next_cursor: {type: [string, 'null']}

    AdminToken:
      type: object
      required: [id, name, role, created_at, revoked, revoked_at]
      properties:
        id: {type: integer, format: int64}
        name: {type: string, description: Who or what uses it.}
        role: {$ref: '#/components/schemas/Role'}
        created_at: {type: [string, 'null'], format: date-time}
        revoked: {type: boolean}
        revoked_at:
          type: [string, 'null']
          format: date-time
          description: null while not revoked (and for tokens revoked before revocation times were kept).

    CreatedToken:
      allOf:
        - $ref: '#/components/schemas/AdminToken'
        - type: object
          required: [secret]
          properties:
            secret: {type: string, description: 'The bearer token itself, nvc_… (shown this once).'}

    TokenCreate:
      type: object
      required: [name, role]
      additionalProperties: false
      properties:
        name: {type: string, minLength: 1, maxLength: 200}
        role: {$ref: '#/components/schemas/Role'}

    AdminTokenPage:
      type: object
      required: [tokens, next_cursor]
      properties:
        tokens:
          type: array
          items: {$ref: '#/components/schemas/AdminToken'}
        next_cursor: {type: [string, 'null']}

    WebhookEventType:
      type: string
      enum: [job.state_changed]

    Webhook:
      type: object
      required: [id, url, description, events, created_by, created_at, revoked, revoked_at]
      properties:
        id: {type: integer, format: int64}
        url: {type: string, examples: ['http://lims.lab:8081/hooks/navcal']}
        description: {type: string}
        events:
          type: array
          items: {$ref: '#/components/schemas/WebhookEventType'}
        created_by: {type: string}
        created_at: {type: [string, 'null'], format: date-time}
        revoked: {type: boolean}
        revoked_at: {type: [string, 'null'], format: date-time}

    CreatedWebhook:
      allOf:
        - $ref: '#/components/schemas/Webhook'
        - type: object
          required: [secret]
          properties:
            secret:
              type: string
              pattern: '^whsec_[A-Za-z0-9+/]+=*$'
              description: '"whsec_" + base64 of 32 random bytes; the HMAC key is the decoded bytes (shown this once).'

    WebhookCreate:
      type: object
      required: [url]
      additionalProperties: false
      properties:
        url:
          type: string
          maxLength: 2000
          description: An absolute http:// URL (https:// is refused, see createWebhook); no user name, no fragment.
        description: {type: string, maxLength: 500, default: ''}
        events:
          type: array
          minItems: 1
          uniqueItems: true
          description: The event types to receive; every type when left out.
          items: {$ref: '#/components/schemas/WebhookEventType'}

    WebhookPage:
      type: object
      required: [webhooks, next_cursor]
      properties:
        webhooks:
          type: array
          items: {$ref: '#/components/schemas/Webhook'}
        next_cursor: {type: [string, 'null']}

    DeliveryAttempt:
      type: object
      description: One attempt to deliver one event to the webhook.
      required: [id, delivery_id, event_id, event_type, attempt, attempted_at, outcome, http_status, error, duration_ms, next_attempt_at]
      properties:
        id: {type: integer, format: int64}
        delivery_id: {type: integer, format: int64, description: The event's delivery to this webhook; its attempts share it.}
        event_id: {type: string, description: The webhook-id header sent.}
        event_type: {$ref: '#/components/schemas/WebhookEventType'}
        attempt: {type: integer, minimum: 1}
        attempted_at: {type: [string, 'null'], format: date-time}
        outcome: {type: string, enum: [delivered, failed]}
        http_status: {type: [integer, 'null'], description: The receiver's status; null when it never answered.}
        error: {type: [string, 'null'], description: 'Why the attempt failed (network error, timeout, non-2xx status); null when delivered.'}
        duration_ms: {type: integer, minimum: 0}
        next_attempt_at:
          type: [string, 'null']
          format: date-time
          description: When the next attempt is due after this failed one; null when delivered or given up.

    DeliveryPage:
      type: object
      required: [deliveries, next_cursor]
      properties:
        deliveries:
          type: array
          items: {$ref: '#/components/schemas/DeliveryAttempt'}
        next_cursor: {type: [string, 'null']}

    JobStateChangedEvent:
      type: object
      required: [type, timestamp, data]
      properties:
        type: {type: string, const: job.state_changed}
        timestamp: {type: string, format: date-time, description: When the change was seen (not when it was sent).}
        data:
          type: object
          required: [job, previous_state]
          properties:
            job: {$ref: '#/components/schemas/Job'}
            previous_state:
              oneOf:
                - $ref: '#/components/schemas/JobState'
                - type: 'null'
              description: null for a job first seen since the server started.

    JobState:
      type: string
      description: |
        queued → running ⇄ awaiting_operator → analysing → in_review → approved → issued;
        `done` when a job has no review step; failed, cancelled, interrupted (after a crash).
      enum: [queued, running, awaiting_operator, analysing, in_review, approved, issued, done, failed, cancelled, interrupted]

    CalibrationItem:
      type: string
      description: Item identities of SPEC §7.1.
      enum: [appearance, scale_factor, bias, misalignment, velocity, position, attitude, outage_hold, accel, bias_stability]

    JobCreate:
      type: object
      description: |
        A calibration job request, exactly as this version accepts it. The server
        validates it (400 naming the `field` as a JSON pointer; unknown fields are
        refused), fills the specification's defaults, and returns the normalised
        request in `Job.params`. Every item of the specification runs:
        `appearance` (the operator's checklist, answered through the prompts
        routes), the table items `scale_factor`, `bias`, `misalignment`, `accel`
        and `bias_stability`, and the simulator items `velocity`, `position`,
        `attitude` and `outage_hold`. A station runs them in that order, whatever
        the order of `items`: the table results feed the simulator's IMU.
      required: [station]
      additionalProperties: false
      properties:
        station: {type: string, description: Station id (see GET /stations); 404 when unknown.}
        customer: {type: integer, format: int64, minimum: 1, description: A registered customer (400 when not); taken from the terminal when only that is given.}
        terminal: {type: integer, format: int64, minimum: 1, description: The registered terminal under test; its limits give the results' conformity.}
        kind:
          type: string
          enum: [first, subsequent, in_use]
          description: |
            The kind of calibration (§7.1). Without `items` the job has every item of
            the kind (first: all ten; subsequent and in use: appearance, velocity,
            position, attitude, outage_hold); with `items`, each must belong to it.
        items:
          type: array
          minItems: 1
          description: Items to run, each once; required without `kind`.
          items: {$ref: '#/components/schemas/CalibrationItem'}
        params:
          type: object
          description: Per-item parameters, keyed by an item of `items`.
          additionalProperties: false
          properties:
            scale_factor:
              type: object
              additionalProperties: false
              properties:
                rates_dps:
                  type: array
                  minItems: 2
                  maxItems: 30
                  description: Rate magnitudes in °/s, each run in both directions; 0.001 up to the table's limit.
                  items: {type: number, exclusiveMinimum: 0}
                  default: [5, 10, 20, 50, 100, 200]
                orientations:
                  type: array
                  minItems: 1
                  items: {type: string, enum: ['+x', '-x', '+y', '-y', '+z', '-z']}
                  default: ['+x', '+y', '+z']
                min_record_s: {type: number, minimum: 0.1, maximum: 36000, default: 10, description: At least this long, a whole number of turns.}
                settle_s: {type: number, minimum: 0, maximum: 3600, default: 2}
                accel_dps2: {type: number, minimum: 0.1, maximum: 1000, default: 50}
            misalignment:
              type: object
              description: Used only when the job's scale factor does not cover every axis (its steps serve both otherwise).
              additionalProperties: false
              properties:
                rates_dps: {type: array, minItems: 2, maxItems: 30, items: {type: number, exclusiveMinimum: 0}, default: [10, 50, 100]}
                min_record_s: {type: number, minimum: 0.1, maximum: 36000, default: 10}
                settle_s: {type: number, minimum: 0, maximum: 3600, default: 2}
                accel_dps2: {type: number, minimum: 0.1, maximum: 1000, default: 50}
            bias:
              type: object
              description: Four-position (§7.2.3), headings ψ₀, +90°, +180°, +270°.
              additionalProperties: false
              properties:
                orientation: {type: string, enum: ['+x', '-x', '+y', '-y', '+z', '-z'], default: '+z'}
                first_heading_deg: {type: number, minimum: 0, maximum: 360, default: 0}
                dwell_s: {type: number, minimum: 1, maximum: 36000, default: 300, description: Per position; under 300 s is a stated deviation.}
                settle_s: {type: number, minimum: 0, maximum: 3600, default: 10}
            accel:
              type: object
              description: Six positions (±X, ±Y, ±Z up); the six-position formulas and the 12-parameter fit.
              additionalProperties: false
              properties:
                heading_deg: {type: number, minimum: 0, maximum: 360, default: 0}
                dwell_s: {type: number, minimum: 1, maximum: 36000, default: 300}
                settle_s: {type: number, minimum: 0, maximum: 3600, default: 10}
            bias_stability:
              type: object
              description: One static record; B_s over the smoothing time and the Allan deviation (§7.2.3).
              additionalProperties: false
              properties:
                orientation: {type: string, enum: ['+x', '-x', '+y', '-y', '+z', '-z'], default: '+z'}
                heading_deg: {type: number, minimum: 0, maximum: 360, default: 0}
                duration_s: {type: number, minimum: 1, maximum: 86400, default: 3600, description: At least three smoothing times; under 3600 s is a stated deviation.}
                settle_s: {type: number, minimum: 0, maximum: 3600, default: 60}
                smoothing_s: {type: number, minimum: 0.01, maximum: 1000, default: 10}
            velocity:
              $ref: '#/components/schemas/NavRunParams'
              description: §7.2.7. Defaults runs 3, wait_s 180, record_s 900, output_rate_hz 200.
            position:
              $ref: '#/components/schemas/NavItemParams'
              description: §7.2.5.1 on the simulator (defaults runs 3, wait_s 180, record_s 3600, output_rate_hz 10; with attitude on the simulator too, these runs give both), or §7.2.5.2 on the road with `method` road.
            attitude:
              $ref: '#/components/schemas/NavItemParams'
              description: §7.2.6 with runs of its own (refused when position is on the simulator in the job too; its runs serve both), or on the road with `method` road. Defaults as position.
            outage_hold:
              type: object
              description: §7.2.8. Joint simulation for aided_s, then every signal cut exactly there (a SIGNAL timed on the simulator's scenario time); the terminal's last solution before the cut must be aided, or the run fails saying so.
              additionalProperties: false
              properties:
                aided_s: {type: number, minimum: 30, maximum: 7200, default: 900}
                after_s:
                  type: array
                  minItems: 1
                  maxItems: 10
                  description: Hold times after the cut, increasing.
                  items: {type: number, minimum: 1, maximum: 14400}
                  default: [60, 600, 3600]
                output_rate_hz: {type: number, minimum: 1, maximum: 200, default: 10}
            road:
              $ref: '#/components/schemas/RoadParams'
            simulator:
              type: object
              description: Settings every simulator item of the job shares (only with an item run on the simulator).
              additionalProperties: false
              properties:
                grade: {type: string, enum: [dgnss, rtk], default: dgnss, description: The GNSS solution the simulated signal supports (§5.6).}
                speed_mps: {type: number, minimum: 0.5, maximum: 100, default: 10, description: Cruise speed of navcal's default dynamic scenario.}
                imu_from_job:
                  type: integer
                  minimum: 0
                  default: 0
                  description: A job whose table results feed the simulator's IMU error model (§7.2.5.1 a); 0 = this job's own table items. A job with neither runs an error-free simulated IMU, stated as a deviation.
                lever_arm_b_m:
                  type: array
                  minItems: 3
                  maxItems: 3
                  items: {type: number, minimum: -50, maximum: 50}
                  default: [0, 0, 0]
                  description: The GNSS antenna's phase centre from the terminal's IMU in the body frame (x forward, y left, z up) [m]. The simulator makes its fixes there; the terminal must be installed with the same arm.
        priority:
          type: integer
          minimum: 0
          maximum: 9
          default: 0
          description: Higher runs first on its station; first come first served within a priority.
        environment:
          type: object
          additionalProperties: false
          required: [temperature_c, humidity_pct]
          description: |
            The environment as entered (for a station without a sensor; a station
            with one reads it before each item and simulator run). Outside
            (20 ± 3) °C or 30–85 % RH (§6.1) the job holds in `awaiting_operator`
            until a reading within is taken or entered, and the hold is a
            deviation of the job. A table item on a station with neither is a
            deviation too.
          properties:
            temperature_c: {type: number, minimum: -40, maximum: 85}
            humidity_pct: {type: number, minimum: 0, maximum: 100}

    Job:
      type: object
      required: [id, station, state]
      additionalProperties: true
      properties:
        id: {type: integer, format: int64, minimum: 1}
        station: {type: string}
        state: {$ref: '#/components/schemas/JobState'}
        progress: {type: number, minimum: 0, maximum: 1}
        message: {type: string, description: 'What the job is doing now, why it waits (a standard past due), or why it failed.'}
        customer: {type: [integer, 'null'], format: int64}
        terminal: {type: [integer, 'null'], format: int64}
        kind: {type: [string, 'null'], enum: [first, subsequent, in_use, null], description: The kind of calibration; null for a job of single items.}
        items:
          type: array
          items: {$ref: '#/components/schemas/CalibrationItem'}
        params:
          type: object
          description: The request as accepted (normalised, defaults filled).
          additionalProperties: true
        created_by: {type: string}
        created_at: {type: string, format: date-time, description: ISO-8601 UTC.}
        started_at: {type: [string, 'null'], format: date-time}
        finished_at: {type: [string, 'null'], format: date-time}
        priority: {type: integer, minimum: 0, maximum: 9}
        revision:
          type: integer
          format: int64
          description: Raised by every change of the job; of two snapshots of one job, the one with the higher revision is the newer.
        deviations:
          type: array
          description: What the request shortens or leaves out against the specification, in words, and what arose while it ran (an environment hold, a failed sensor).
          items: {type: string}
        plan:
          type: object
          required: [items, planned_s, eta]
          description: The items in the order the station runs them, with their planned device time; the ETA while a station runs the job (null while it waits for the operator, and otherwise).
          properties:
            items:
              type: array
              items:
                type: object
                required: [item, planned_s, state]
                properties:
                  item: {$ref: '#/components/schemas/CalibrationItem'}
                  planned_s: {type: number, description: Device time by its parameters; 0 for the checklist and road items.}
                  state: {type: string, enum: [pending, running, done, not_run]}
            planned_s: {type: number}
            eta: {type: [string, 'null'], format: date-time, description: 'When acquisition should end, at the pace device time has gone so far.'}

    NavItemParams:
      type: object
      additionalProperties: false
      description: |
        Position or attitude. With `method` road the item is measured from two
        uploaded logs of a drive (POST /jobs/{id}/uploads/{log}) and takes no
        other key here; position and attitude on the road share the logs.
      properties:
        method: {type: string, enum: [simulator, road], default: simulator}
        runs: {type: integer, minimum: 1, maximum: 10, description: Repeated runs; the precision needs at least 2; under 3 is a stated deviation.}
        wait_s: {type: number, minimum: 1, maximum: 3600}
        record_s: {type: number, minimum: 10, maximum: 86400}
        output_rate_hz: {type: number, minimum: 1, maximum: 200}

    RoadParams:
      type: object
      additionalProperties: false
      description: |
        The road method (§7.2.5.2; only with an item whose method is road): the
        terminal's output point relative to the reference system's, and the
        reference's stated accuracy (1σ), the Type B inputs of the deviations.
        The defaults stand for a post-processed reference INS/RTK: give your
        reference system's certificate values. As `navcal analyze road`'s
        --lever-arm-body, --lever-arm, --u-position, --u-velocity,
        --u-attitude-deg, --u-time-tag-s and --u-lever-arm.
      properties:
        lever_arm_body_m: {type: array, minItems: 3, maxItems: 3, items: {type: number, minimum: -50, maximum: 50}, default: [0, 0, 0], description: 'Reference body frame: x forward, y left, z up.'}
        lever_arm_enu_m: {type: array, minItems: 3, maxItems: 3, items: {type: number, minimum: -50, maximum: 50}, default: [0, 0, 0], description: A fixed east, north, up offset.}
        u_position_m: {type: array, minItems: 3, maxItems: 3, items: {type: number, minimum: 0, maximum: 100}, default: [0.02, 0.02, 0.03], description: Per ENU axis.}
        u_velocity_mps: {type: array, minItems: 3, maxItems: 3, items: {type: number, minimum: 0, maximum: 10}, default: [0.01, 0.01, 0.01]}
        u_attitude_deg: {type: array, minItems: 3, maxItems: 3, items: {type: number, minimum: 0, maximum: 10}, default: [0.02, 0.01, 0.01], description: Heading, pitch, roll.}
        u_time_tag_s: {type: number, minimum: 0, maximum: 1, default: 0.001}
        u_lever_arm_m: {type: number, minimum: 0, maximum: 1, default: 0.005}

    NavRunParams:
      type: object
      additionalProperties: false
      properties:
        runs: {type: integer, minimum: 1, maximum: 10, description: Repeated runs; the precision needs at least 2; under 3 is a stated deviation.}
        wait_s: {type: number, minimum: 1, maximum: 3600, description: The recording window opens this long after the scenario starts (the terminal aligns and fixes meanwhile).}
        record_s: {type: number, minimum: 10, maximum: 86400}
        output_rate_hz: {type: number, minimum: 1, maximum: 200, description: The terminal's $GPFPD rate.}

    Step:
      type: object
      required: [seq, item, run, kind, t_start_ns, t_end_ns, state]
      properties:
        seq: {type: integer}
        item: {$ref: '#/components/schemas/CalibrationItem'}
        run: {type: integer, minimum: 1}
        kind: {type: string, enum: [rate, four_position, six_position, static, prompt, simulator_run, road_log]}
        orientation: {type: string, description: 'Body axis up, "+x" … "-z".'}
        heading_deg: {type: number, description: Table azimuth, clockwise seen from above.}
        rate_dps: {type: number, description: Table rate about up, right-handed.}
        t_start_ns: {type: integer, format: int64, description: First sample's device time tag, ns since the GPS epoch.}
        t_end_ns: {type: integer, format: int64}
        state: {type: string, enum: [done]}
        params:
          type: object
          description: >-
            What the step recorded with: turns and settling on the table; a
            simulator run's start_ns, scenario_s, output rate, grade and seeds,
            and for the outage run the cut's time tag cut_ns.

    JobPage:
      type: object
      required: [jobs, next_cursor]
      properties:
        jobs:
          type: array
          items: {$ref: '#/components/schemas/Job'}
        next_cursor:
          type: [string, 'null']
          description: Pass as `cursor` for the next page; null on the last page.

    Result:
      type: object
      required: [item, quantity, value, unit]
      properties:
        item: {$ref: '#/components/schemas/CalibrationItem'}
        axis: {type: string, description: '"x", "y", "z", or "" when not per axis.'}
        quantity: {type: string, examples: [K, K_error_ppm, nonlinearity_ppm, asymmetry_ppm]}
        value: {type: number}
        unit: {type: string, examples: ['1', ppm, °/h]}
        U: {type: [number, 'null'], description: Expanded uncertainty; null when not stated.}
        k: {type: [number, 'null'], description: Coverage factor.}
        run: {type: integer, minimum: 1, description: The run of a per-run result (absent otherwise).}
        after_s: {type: number, description: The hold time after the GNSS cut (outage_hold only).}
        limit: {type: number, description: The job's terminal's limit for this item and quantity, where it sets one.}
        conforms: {type: [boolean, 'null'], description: With `limit`; null when the interval value ± U straddles it.}
        decision_rule: {type: string}

    Device:
      type: object
      description: A device of the station and the link an outside client can use to talk to it directly.
      required: [kind, protocol, endpoint]
      additionalProperties: true
      properties:
        kind: {type: string, enum: [turntable, simulator, terminal]}
        protocol:
          type: string
          description: >-
            caltt-3 (Modbus TCP), gsim-1 (JSON lines), gsim-imu-tcp (the simulated IMU's
            output, $GTIMU or binary frames), gtimu-tcp / gpfpd-tcp / inspvaxa-tcp (the
            terminal's stream in the format it starts with), ncsdk-tcp (the terminal's
            SDK control link).
          examples: [caltt-3, gsim-1, gtimu-tcp, ncsdk-tcp]
        endpoint: {type: string, examples: ['127.0.0.1:40123']}

    Station:
      type: object
      required: [id, name, state]
      additionalProperties: true
      properties:
        id: {type: string}
        name: {type: string}
        state: {type: string, description: 'e.g. "idle", "busy", "fault".'}
        current_job: {type: [integer, 'null'], format: int64}
        devices:
          type: array
          items: {$ref: '#/components/schemas/Device'}

    # ---- WebSocket messages --------------------------------------------------------
    Topic:
      type: string
      enum: [jobs, stations, samples]

    ClientMessage:
      oneOf:
        - $ref: '#/components/schemas/SubscribeMessage'
      discriminator:
        propertyName: type
        mapping:
          subscribe: '#/components/schemas/SubscribeMessage'

    SubscribeMessage:
      type: object
      description: Replaces the connection's subscription with `topics`.
      required: [type, id, topics]
      properties:
        type: {type: string, const: subscribe}
        id: {type: integer, description: Request id echoed in the `ResultMessage`.}
        topics:
          type: array
          items: {$ref: '#/components/schemas/Topic'}

    ServerMessage:
      oneOf:
        - $ref: '#/components/schemas/HelloMessage'
        - $ref: '#/components/schemas/ResultMessage'
        - $ref: '#/components/schemas/JobUpdatedMessage'
        - $ref: '#/components/schemas/StationUpdatedMessage'
        - $ref: '#/components/schemas/SampleMessage'
        - $ref: '#/components/schemas/PromptMessage'
      discriminator:
        propertyName: type
        mapping:
          hello: '#/components/schemas/HelloMessage'
          result: '#/components/schemas/ResultMessage'
          job.updated: '#/components/schemas/JobUpdatedMessage'
          station.updated: '#/components/schemas/StationUpdatedMessage'
          sample: '#/components/schemas/SampleMessage'
          prompt: '#/components/schemas/PromptMessage'

    Customer:
      type: object
      required: [id, name, address]
      properties:
        id: {type: integer, format: int64}
        name: {type: string}
        address: {type: string}
        created_by: {type: string}
        created_at: {type: [string, 'null'], format: date-time}
        updated_at: {type: [string, 'null'], format: date-time}
    CustomerCreate:
      type: object
      additionalProperties: false
      required: [name, address]
      properties:
        name: {type: string, minLength: 1, maxLength: 200}
        address: {type: string, minLength: 1, maxLength: 1000}
    CustomerUpdate:
      type: object
      additionalProperties: false
      properties:
        name: {type: string, minLength: 1, maxLength: 200}
        address: {type: string, minLength: 1, maxLength: 1000}
    TerminalLimits:
      type: object
      description: >-
        The terminal's own specification: `{"<item>.<quantity>": limit}` in the
        quantity's unit, e.g. `{"position.deviation_m": 0.5, "bias.bias_dph": 1}`.
        A result of that item and quantity (any axis) then states `limit`,
        `conforms` and the `decision_rule` (ILAC-G8 guarded acceptance, w = U).
      additionalProperties: {type: number, exclusiveMinimum: 0}
    Terminal:
      type: object
      required: [id, customer, maker, model, serial, limits]
      properties:
        id: {type: integer, format: int64}
        customer: {type: integer, format: int64}
        maker: {type: string}
        model: {type: string}
        serial: {type: string}
        limits: {$ref: '#/components/schemas/TerminalLimits'}
        created_by: {type: string}
        created_at: {type: [string, 'null'], format: date-time}
        updated_at: {type: [string, 'null'], format: date-time}
    TerminalCreate:
      type: object
      additionalProperties: false
      required: [customer, maker, model, serial]
      properties:
        customer: {type: integer, format: int64, minimum: 1}
        maker: {type: string, minLength: 1, maxLength: 200}
        model: {type: string, minLength: 1, maxLength: 200}
        serial: {type: string, minLength: 1, maxLength: 200, description: 'Maker, model and serial identify a terminal: registered once (409).'}
        limits: {$ref: '#/components/schemas/TerminalLimits'}
    TerminalUpdate:
      type: object
      additionalProperties: false
      properties:
        limits: {$ref: '#/components/schemas/TerminalLimits'}
    Standard:
      type: object
      required: [id, name, identity, certificate, U, due, station]
      properties:
        id: {type: integer, format: int64}
        name: {type: string}
        identity: {type: string}
        certificate: {type: string}
        U: {type: string, description: The uncertainty as its certificate states it.}
        due: {type: string, format: date, description: 'Valid through this day; from the next the station holds its queue.'}
        station: {type: string}
        overdue: {type: boolean, description: In a station's listing only.}
        created_by: {type: string}
        created_at: {type: [string, 'null'], format: date-time}
        updated_at: {type: [string, 'null'], format: date-time}
    StandardCreate:
      type: object
      additionalProperties: false
      required: [name, identity, certificate, U, due, station]
      properties:
        name: {type: string, minLength: 1, maxLength: 200}
        identity: {type: string, minLength: 1, maxLength: 200}
        certificate: {type: string, minLength: 1, maxLength: 200}
        U: {type: string, minLength: 1, maxLength: 200}
        due: {type: string, format: date}
        station: {type: string, description: A station id (see GET /stations).}
    StandardUpdate:
      type: object
      additionalProperties: false
      properties:
        certificate: {type: string, minLength: 1, maxLength: 200}
        U: {type: string, minLength: 1, maxLength: 200}
        due: {type: string, format: date}

    Prompt:
      type: object
      required: [id, text, choices, answered, answer, remark, answered_by, asked_at, answered_at]
      properties:
        id: {type: string}
        text: {type: string}
        choices:
          type: array
          items: {type: string}
        answered: {type: boolean}
        answer: {type: [string, 'null']}
        remark: {type: string}
        answered_by: {type: [string, 'null']}
        asked_at: {type: [string, 'null'], format: date-time}
        answered_at: {type: [string, 'null'], format: date-time}

    PromptMessage:
      type: object
      description: A job has put a prompt to the operator and waits in `awaiting_operator`.
      required: [type, station, job_id, prompt]
      additionalProperties: true
      properties:
        type: {type: string, const: prompt}
        station: {type: string}
        job_id: {type: integer, format: int64}
        prompt:
          type: object
          required: [id, text, choices, answered]
          properties:
            id: {type: string}
            text: {type: string}
            choices:
              type: array
              items: {type: string}
            answered: {type: boolean}

    HelloMessage:
      type: object
      required: [type, version, user]
      properties:
        type: {type: string, const: hello}
        version: {type: string}
        user:
          type: object
          description: The authenticated principal.
          required: [name, role, kind]
          properties:
            kind: {type: string, enum: [user, token]}
            name: {type: string}
            role: {$ref: '#/components/schemas/Role'}

    ResultMessage:
      type: object
      required: [type, id, ok]
      properties:
        type: {type: string, const: result}
        id: {type: [integer, 'null'], description: The request's id; null when the request had none.}
        ok: {type: boolean}
        error: {type: string, description: Present when ok is false.}

    JobUpdatedMessage:
      type: object
      required: [type, job]
      additionalProperties: true
      properties:
        type: {type: string, const: job.updated}
        job: {$ref: '#/components/schemas/Job'}

    StationUpdatedMessage:
      type: object
      required: [type, station]
      additionalProperties: true
      properties:
        type: {type: string, const: station.updated}
        station: {$ref: '#/components/schemas/Station'}

    SampleMessage:
      type: object
      description: A decimated live sample of a running job (device time in ns since the GPS epoch).
      required: [type, job, stream]
      additionalProperties: true
      properties:
        type: {type: string, const: sample}
        job: {type: integer, format: int64}
        stream: {type: string}
        t_ns: {type: integer, format: int64}
        gyro_dps:
          type: array
          items: {type: number}
          minItems: 3
          maxItems: 3
        accel_mps2:
          type: array
          items: {type: number}
          minItems: 3
          maxItems: 3
