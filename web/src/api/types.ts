// Domain types of the navcal API, taken from the schema generated from
// api/openapi.yaml (`npm run gen:api`). Components import from here, never from
// the generated file, so a renamed schema is fixed in one place.
import type { components, paths } from './schema';

type Schemas = components['schemas'];

export type Role = Schemas['Role'];
export type User = Schemas['User'];
export type Session = Schemas['Session'];
export type TokenIdentity = Schemas['TokenIdentity'];
export type Problem = Schemas['Problem'];

export type Job = Schemas['Job'];
export type JobState = Schemas['JobState'];
export type JobCreate = Schemas['JobCreate'];
export type JobPage = Schemas['JobPage'];
export type CalibrationItem = Schemas['CalibrationItem'];
export type Result = Schemas['Result'];
export type Prompt = Schemas['Prompt'];
export type JobPlan = NonNullable<Schemas['Job']['plan']>;
export type RoadUpload = JsonBody<paths['/jobs/{id}/uploads/{log}']['post']['responses'][201]>;

export type Station = Schemas['Station'];
export type Device = Schemas['Device'];

export type Topic = Schemas['Topic'];
export type ClientMessage = Schemas['ClientMessage'];
export type SubscribeMessage = Schemas['SubscribeMessage'];
export type ServerMessage = Schemas['ServerMessage'];
export type HelloMessage = Schemas['HelloMessage'];
export type ResultMessage = Schemas['ResultMessage'];
export type JobUpdatedMessage = Schemas['JobUpdatedMessage'];
export type StationUpdatedMessage = Schemas['StationUpdatedMessage'];
export type SampleMessage = Schemas['SampleMessage'];
export type ServerMessageType = ServerMessage['type'];
export type ServerMessageOf<T extends ServerMessageType> = Extract<ServerMessage, { type: T }>;

type JsonBody<R> = R extends { content: { 'application/json': infer B } } ? B : never;

export type StationList = JsonBody<paths['/stations']['get']['responses'][200]>;
export type ResultList = JsonBody<paths['/jobs/{id}/results']['get']['responses'][200]>;
export type MeResponse = JsonBody<paths['/auth/me']['get']['responses'][200]>;
