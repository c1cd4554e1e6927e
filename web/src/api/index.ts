export * as api from './rest';
export { ApiProblem } from './problem';
export { LiveSocket } from './ws';
export type { ConnectionState } from './ws';
export type * from './types';
