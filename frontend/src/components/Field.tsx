import { useId, type ComponentProps, type ReactNode } from 'react';

interface FieldShellProps {
  label: ReactNode;
  unit?: string;
  hint?: ReactNode;
  error?: string;
}

function Shell({ id, label, unit, hint, error, children }: FieldShellProps & { id: string; children: ReactNode }) {
  return (
    <div className="field">
      <label htmlFor={id}>
        {label}
        {unit && <span className="unit"> [{unit}]</span>}
      </label>
      {children}
      {hint && !error && (
        <span className="field-hint" id={`${id}-hint`}>
          {hint}
        </span>
      )}
      {error && (
        <span className="field-error" id={`${id}-error`} role="alert">
          {error}
        </span>
      )}
    </div>
  );
}

function describedBy(id: string, hint: ReactNode, error?: string): string | undefined {
  if (error) return `${id}-error`;
  if (hint) return `${id}-hint`;
  return undefined;
}

export function TextField({
  label,
  unit,
  hint,
  error,
  ...input
}: FieldShellProps & Omit<ComponentProps<'input'>, 'id'>) {
  const id = useId();
  return (
    <Shell id={id} label={label} unit={unit} hint={hint} error={error}>
      <input
        id={id}
        type="text"
        aria-invalid={error ? true : undefined}
        aria-describedby={describedBy(id, hint, error)}
        {...input}
      />
    </Shell>
  );
}

export function SelectField({
  label,
  unit,
  hint,
  error,
  children,
  ...select
}: FieldShellProps & Omit<ComponentProps<'select'>, 'id'>) {
  const id = useId();
  return (
    <Shell id={id} label={label} unit={unit} hint={hint} error={error}>
      <select id={id} aria-invalid={error ? true : undefined} aria-describedby={describedBy(id, hint, error)} {...select}>
        {children}
      </select>
    </Shell>
  );
}

export function TextAreaField({
  label,
  unit,
  hint,
  error,
  ...textarea
}: FieldShellProps & Omit<ComponentProps<'textarea'>, 'id'>) {
  const id = useId();
  return (
    <Shell id={id} label={label} unit={unit} hint={hint} error={error}>
      <textarea
        id={id}
        aria-invalid={error ? true : undefined}
        aria-describedby={describedBy(id, hint, error)}
        {...textarea}
      />
    </Shell>
  );
}
