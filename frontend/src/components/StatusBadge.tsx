import type { SessionState } from '../api/types';

export type Tone = 'ok' | 'warning' | 'danger' | 'neutral';

/**
 * Coloured pill with an icon (from CSS) and a text label, so status never
 * depends on colour alone. The element's text content is exactly `label`.
 */
export function StatusBadge({
  tone,
  label,
  large = false,
  testId,
  title,
}: {
  tone: Tone;
  label: string;
  large?: boolean;
  testId?: string;
  title?: string;
}) {
  return (
    <span className={`badge badge-${tone}${large ? ' badge-large' : ''}`} data-testid={testId} title={title}>
      {label}
    </span>
  );
}

const STATE_TONE: Record<SessionState, Tone> = {
  running: 'ok',
  stopped: 'neutral',
  estopped: 'danger',
  faulted: 'danger',
};

export function sessionStateTone(state: string): Tone {
  return STATE_TONE[state as SessionState] ?? 'warning';
}

export function SessionStateBadge({ state, large, testId }: { state: string; large?: boolean; testId?: string }) {
  return <StatusBadge tone={sessionStateTone(state)} label={state} large={large} testId={testId} />;
}
