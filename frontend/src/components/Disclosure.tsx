import { useState, type ReactNode } from 'react';

const PREFIX = 'rehab.disclosure.';

function remembered(key: string): boolean {
  try {
    return window.localStorage.getItem(PREFIX + key) === 'open';
  } catch {
    return false; // storage blocked: closed, as the first time
  }
}

/**
 * A collapsed section for engineers (controller internals, raw channels) that
 * remembers, per `storageKey`, whether it was left open. Its content is mounted
 * only while open, so closed charts cost nothing.
 */
export function Disclosure({
  storageKey,
  title,
  testId,
  children,
}: {
  storageKey: string;
  title: ReactNode;
  testId?: string;
  children: ReactNode;
}) {
  const [open, setOpen] = useState(() => remembered(storageKey));
  return (
    <details
      className="disclosure"
      open={open}
      data-testid={testId}
      onToggle={(e) => {
        const next = (e.currentTarget as HTMLDetailsElement).open;
        setOpen(next);
        try {
          window.localStorage.setItem(PREFIX + storageKey, next ? 'open' : 'closed');
        } catch {
          // not remembered: fine
        }
      }}
    >
      <summary data-testid={testId ? `${testId}-toggle` : undefined}>{title}</summary>
      {open && <div className="disclosure-body">{children}</div>}
    </details>
  );
}
