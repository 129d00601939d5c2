import { Link } from 'react-router-dom';
import type { TimelineEntry } from '../../api/recordTypes';
import { formatDateTime } from '../../lib/format';

const KIND_LABEL: Record<string, string> = {
  session: 'Session',
  identification: 'Identification',
  created: 'Record created',
  limits_changed: 'Limits changed',
};

/** Patient history, newest first as the server sends it; sessions link to their review. */
export function Timeline({ entries }: { entries: TimelineEntry[] }) {
  if (entries.length === 0) {
    return (
      <p className="muted" data-testid="timeline">
        Nothing recorded yet.
      </p>
    );
  }
  return (
    <ol className="timeline" data-testid="timeline">
      {entries.map((e, i) => (
        <li key={`${e.at}-${i}`} className={`timeline-item timeline-${e.kind}`} data-kind={e.kind} data-testid="timeline-item">
          <span className="timeline-at">
            <time dateTime={e.at}>{formatDateTime(e.at)}</time> · {KIND_LABEL[e.kind] ?? e.kind}
          </span>
          <span className="timeline-title">
            {e.kind === 'session' && e.session_id ? (
              <Link
                to={`/sessions/${encodeURIComponent(e.session_id)}/review`}
                data-testid={`timeline-session-${e.session_id}`}
              >
                {e.title || 'Session'} — review
              </Link>
            ) : (
              e.title
            )}
          </span>
        </li>
      ))}
    </ol>
  );
}
