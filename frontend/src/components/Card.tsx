import type { ReactNode } from 'react';

export function Card({ title, children, className }: { title?: ReactNode; children: ReactNode; className?: string }) {
  return (
    <section className={['card', className].filter(Boolean).join(' ')}>
      {title !== undefined && <h2>{title}</h2>}
      {children}
    </section>
  );
}

/** Alert box; `danger` ones are announced to screen readers immediately. */
export function Alert({
  tone = 'danger',
  title,
  children,
  testId,
}: {
  tone?: 'danger' | 'warning' | 'info';
  title?: ReactNode;
  children?: ReactNode;
  testId?: string;
}) {
  return (
    <div className={`alert alert-${tone}`} role={tone === 'danger' ? 'alert' : 'status'} data-testid={testId}>
      {title !== undefined && <span className="alert-title">{title}</span>}
      {children}
    </div>
  );
}
