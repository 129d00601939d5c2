import { Link } from 'react-router-dom';
import { api } from '../api/client';
import type { Device } from '../api/types';
import { Alert, Card } from '../components/Card';
import { StatusBadge } from '../components/StatusBadge';
import { usePolling } from '../lib/usePolling';
import { SESSION_KINDS } from '../lib/sessionKinds';

const POLL_MS = 2000;

/** An idle online device of a kind the New session page has a form for. */
export function canStartSession(d: Device): boolean {
  return d.online && SESSION_KINDS.has(d.kind) && d.busy_session_id === null;
}

function formatPeriodMs(periodS: number): string {
  return Number.isFinite(periodS) ? (periodS * 1000).toFixed(1) : '—';
}

function ActionCell({ device }: { device: Device }) {
  if (canStartSession(device)) {
    return (
      <Link
        className="btn btn-primary btn-small"
        to={`/session/new?device=${encodeURIComponent(device.id)}`}
        data-testid={`start-session-${device.id}`}
      >
        Start session
      </Link>
    );
  }
  let why = 'Not available';
  if (!device.online) why = 'Offline';
  else if (device.busy_session_id) why = 'In use';
  else if (!SESSION_KINDS.has(device.kind)) why = 'No session form for this kind';
  return <span className="muted">{why}</span>;
}

export function DevicesPage() {
  const { data: devices, error, updatedAt } = usePolling((signal) => api.listDevices(signal, true), POLL_MS);

  return (
    <>
      <div className="page-header">
        <h1>Devices</h1>
        <span className="spacer" />
        {updatedAt !== null && (
          <span className="muted" data-testid="devices-updated">
            Updated {new Date(updatedAt).toLocaleTimeString()}
          </span>
        )}
      </div>
      {error && (
        <Alert tone="danger" title="Could not load devices" testId="devices-error">
          {error}
          {devices && ' — showing the last known list.'}
        </Alert>
      )}
      <Card>
        {devices === undefined ? (
          <p className="muted">{error ? 'No device list yet.' : 'Loading devices…'}</p>
        ) : devices.length === 0 ? (
          <p className="muted">No devices are registered.</p>
        ) : (
          <div className="table-wrap">
            <table className="table" data-testid="devices-table">
              <thead>
                <tr>
                  <th scope="col">Device</th>
                  <th scope="col">Kind</th>
                  <th scope="col">Online</th>
                  <th scope="col">Busy</th>
                  <th scope="col" className="num">
                    Period [ms]
                  </th>
                  <th scope="col">Action</th>
                </tr>
              </thead>
              <tbody>
                {devices.map((d) => (
                  <tr key={d.id} data-testid={`device-row-${d.id}`}>
                    <td>
                      <strong className="mono">{d.id}</strong>
                      {d.site && <div className="muted">{d.site}</div>}
                    </td>
                    <td>{d.kind}</td>
                    <td>
                      {d.online ? (
                        <StatusBadge tone="ok" label="online" />
                      ) : (
                        <StatusBadge tone="warning" label="offline" />
                      )}
                    </td>
                    <td>
                      {d.busy_session_id ? (
                        <Link to={`/session/${encodeURIComponent(d.busy_session_id)}`}>
                          Session {d.busy_session_id.slice(0, 8)}
                        </Link>
                      ) : (
                        <span className="muted">idle</span>
                      )}
                    </td>
                    <td className="num">{formatPeriodMs(d.period_s)}</td>
                    <td>
                      <ActionCell device={d} />
                    </td>
                  </tr>
                ))}
              </tbody>
            </table>
          </div>
        )}
      </Card>
    </>
  );
}
