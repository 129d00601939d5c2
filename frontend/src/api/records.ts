// Typed calls for sign-in, users, patients, recordings and the audit log.
import { request } from './client';
import type {
  Anthropometrics,
  Assignments,
  AuditPage,
  Limits,
  Patient,
  PatientCreate,
  PatientPatch,
  PatientSummary,
  RecordingEvent,
  RecordingSeries,
  RecordingSummary,
  TimelineEntry,
  User,
  UserCreate,
  UserPatch,
} from './recordTypes';
import type { ClinicalSummary, ProgressRow } from '../lib/clinicalSummary';
import { auditQuery, patientsQuery, seriesQuery, type AuditFilters, type SeriesWindow } from '../lib/query';

const enc = encodeURIComponent;

export const auth = {
  /** 401 here means "wrong credentials", not "session expired": no redirect. */
  login: (username: string, password: string) =>
    request<{ user: User }>('/api/auth/login', {
      method: 'POST',
      body: { username, password },
      authRedirect: false,
    }),
  logout: () => request<void>('/api/auth/logout', { method: 'POST', authRedirect: false }),
  /** The start-up check; a 401 just means "not signed in". */
  me: (signal?: AbortSignal) => request<{ user: User }>('/api/auth/me', { signal, authRedirect: false }),
};

export const users = {
  list: (signal?: AbortSignal) => request<User[]>('/api/users', { signal }),
  create: (body: UserCreate) => request<User>('/api/users', { method: 'POST', body }),
  patch: (id: number, body: UserPatch) => request<User>(`/api/users/${id}`, { method: 'PATCH', body }),
};

export const patients = {
  list: (q: string, signal?: AbortSignal) => request<PatientSummary[]>(`/api/patients${patientsQuery(q)}`, { signal }),
  get: (id: number, signal?: AbortSignal) => request<Patient>(`/api/patients/${id}`, { signal }),
  create: (body: PatientCreate) => request<Patient>('/api/patients', { method: 'POST', body }),
  patch: (id: number, body: PatientPatch) => request<Patient>(`/api/patients/${id}`, { method: 'PATCH', body }),
  putAnthropometrics: (id: number, segments: Anthropometrics['segments']) =>
    request<Patient | Anthropometrics>(`/api/patients/${id}/anthropometrics`, { method: 'PUT', body: { segments } }),
  putLimits: (id: number, limits: Limits) =>
    request<Patient | Limits>(`/api/patients/${id}/limits`, { method: 'PUT', body: limits }),
  putAssignments: (id: number, body: Assignments) =>
    request<Patient | Assignments>(`/api/patients/${id}/assignments`, { method: 'PUT', body }),
  timeline: (id: number, signal?: AbortSignal) => request<TimelineEntry[]>(`/api/patients/${id}/timeline`, { signal }),
  /** One row per ended session, oldest first (a first read may compute old sessions' summaries). */
  progress: (id: number, signal?: AbortSignal) =>
    request<ProgressRow[]>(`/api/patients/${id}/progress`, { signal, timeoutMs: 60000 }),
};

export const recordings = {
  series: (
    sessionId: string,
    channels: readonly string[],
    win: SeriesWindow,
    maxPoints: number,
    durationS: number | null,
    signal?: AbortSignal,
  ) =>
    request<RecordingSeries>(
      `/api/sessions/${enc(sessionId)}/recording/series${seriesQuery(channels, win, maxPoints, durationS)}`,
      { signal, timeoutMs: 20000 },
    ),
  events: (sessionId: string, signal?: AbortSignal) =>
    request<RecordingEvent[]>(`/api/sessions/${enc(sessionId)}/recording/events`, { signal }),
  summary: (sessionId: string, signal?: AbortSignal) =>
    request<RecordingSummary>(`/api/sessions/${enc(sessionId)}/recording/summary`, { signal, timeoutMs: 20000 }),
  clinicalSummary: (sessionId: string, signal?: AbortSignal) =>
    request<ClinicalSummary>(`/api/sessions/${enc(sessionId)}/clinical-summary`, { signal, timeoutMs: 30000 }),
  reportUrl: (sessionId: string) => `/api/sessions/${enc(sessionId)}/report.pdf`,
  csvUrl: (sessionId: string) => `/api/sessions/${enc(sessionId)}/export.csv`,
  mcapUrl: (sessionId: string) => `/api/sessions/${enc(sessionId)}/recording.mcap`,
};

export const audit = {
  list: (filters: AuditFilters, offset: number, signal?: AbortSignal) =>
    request<AuditPage>(`/api/audit${auditQuery(filters, offset)}`, { signal }),
};
