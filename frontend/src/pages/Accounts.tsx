/**
 * Administration: the accounts (create with a password shown once, role, deactivate,
 * reset the password) and which patients each therapist may see. Admins only; the
 * server refuses everyone else (403) whatever this page shows.
 */
import { useState } from "preact/hooks";
import { api, errorInfo, unwrap } from "../api/client";
import type { Patient, User } from "../api/types";
import { Field, FormMessage, TextField } from "../components/Field";
import { formatDateTime } from "../lib/time";
import { usePatients, useUsers } from "../lib/entities";
import { useSubmit } from "../lib/useSubmit";
import { checkAccount, newPassword } from "../lib/validation";

type Role = User["role"];

/** The password just set, shown once: the server keeps only its hash. */
interface Shown {
  username: string;
  password: string;
}

export function AccountsPage() {
  const users = useUsers();
  const patients = usePatients();
  const [shown, setShown] = useState<Shown | null>(null);
  const [message, setMessage] = useState("");

  const change = async (u: User, body: { role?: Role; active?: boolean; password?: string }, done: string) => {
    setMessage("");
    try {
      await unwrap(api.PATCH("/api/v1/users/{user_id}", { params: { path: { user_id: u.id } }, body }));
      if (body.password) setShown({ username: u.username, password: body.password });
      setMessage(done);
      users.reload();
    } catch (e) {
      setMessage(errorInfo(e).message);
    }
  };

  return (
    <div class="page">
      <div class="page-head">
        <h1>Accounts</h1>
      </div>
      {shown ? <PasswordOnce shown={shown} onDone={() => setShown(null)} /> : null}
      <section class="card" aria-labelledby="new-account-title">
        <h2 id="new-account-title">New account</h2>
        <NewAccount
          onCreated={(u, password) => {
            setShown({ username: u.username, password });
            users.reload();
          }}
        />
      </section>
      <section class="card" aria-labelledby="accounts-title">
        <h2 id="accounts-title">Every account</h2>
        {message ? (
          <p class="notice" role="status" data-testid="accounts-message">
            {message}
          </p>
        ) : null}
        {users.error ? <p class="error" role="alert">{users.error}</p> : null}
        {users.data ? (
          <table class="list" data-testid="accounts-table">
            <thead>
              <tr>
                <th scope="col">Username</th>
                <th scope="col">Name</th>
                <th scope="col">Role</th>
                <th scope="col">State</th>
                <th scope="col">Created</th>
                <th scope="col">Actions</th>
              </tr>
            </thead>
            <tbody>
              {users.data.map((u) => (
                <tr key={u.id} data-testid={`account-${u.username}`}>
                  <th scope="row">{u.username}</th>
                  <td>{u.full_name}</td>
                  <td>
                    <select
                      aria-label={`Role of ${u.username}`}
                      value={u.role}
                      onChange={(e) => {
                        const role = (e.currentTarget as HTMLSelectElement).value as Role;
                        void change(u, { role }, `${u.username} is now ${role === "admin" ? "an admin" : "a therapist"}.`);
                      }}
                    >
                      <option value="therapist">therapist</option>
                      <option value="admin">admin</option>
                    </select>
                  </td>
                  <td>{u.active ? "active" : <span class="badge badge--warn">deactivated</span>}</td>
                  <td>{formatDateTime(u.created_at)}</td>
                  <td class="actions">
                    <button
                      type="button"
                      onClick={() =>
                        void change(u, { active: !u.active }, `${u.username} is ${u.active ? "deactivated" : "active again"}.`)
                      }
                    >
                      {u.active ? "Deactivate" : "Reactivate"}
                    </button>{" "}
                    <button
                      type="button"
                      onClick={() => void change(u, { password: newPassword() }, `${u.username} has a new password.`)}
                    >
                      Reset the password
                    </button>
                  </td>
                </tr>
              ))}
            </tbody>
          </table>
        ) : null}
      </section>
      <section class="card" aria-labelledby="assign-title">
        <h2 id="assign-title">Patients per therapist</h2>
        <p class="muted small">
          A therapist sees only the patients assigned here (or on the patient's page); admins see every patient.
        </p>
        {users.data && patients.data ? (
          <Assignments
            therapists={users.data.filter((u) => u.role === "therapist" && u.active)}
            patients={patients.data}
            onSaved={() => patients.reload()}
          />
        ) : null}
      </section>
    </div>
  );
}

function PasswordOnce({ shown, onDone }: { shown: Shown; onDone: () => void }) {
  return (
    <section class="card notice" role="status" aria-labelledby="password-title" data-testid="password-once">
      <h2 id="password-title">Password of {shown.username}</h2>
      <p>
        <code data-testid="new-password">{shown.password}</code>
      </p>
      <p class="small">
        Give it to them now: it is shown only this once (the server keeps only its hash). They log in with it as it is.
      </p>
      <button type="button" onClick={onDone}>
        Done, hide it
      </button>
    </section>
  );
}

function NewAccount({ onCreated }: { onCreated: (u: User, password: string) => void }) {
  const [form, setForm] = useState({ username: "", full_name: "", role: "therapist" as Role });
  // A refusal leaves what is typed in the form.
  const submission = useSubmit({
    field: (p) => (p === "username" || p === "full_name" || p === "role" ? p : null),
    invalidMessage: "Please correct the marked fields.",
  });
  const { errors } = submission;

  const submit = async (e: Event) => {
    e.preventDefault();
    const checked = checkAccount(form);
    if (submission.rejected(checked.ok ? {} : checked.errors) || !checked.ok) return;
    const password = newPassword();
    const sent = await submission.send(() => unwrap(api.POST("/api/v1/users", { body: { ...checked.value, password } })));
    if (!sent.ok) return;
    setForm({ username: "", full_name: "", role: "therapist" });
    onCreated(sent.value, password);
  };

  return (
    <form class="form" onSubmit={submit} noValidate data-testid="new-account">
      <div class="row">
        <TextField
          id="username"
          label="Username"
          value={form.username}
          onInput={(v) => setForm({ ...form, username: v })}
          error={errors.username}
          hint="lower-case letters, digits, . _ -; 2–64 characters"
          maxLength={64}
        />
        <TextField
          id="full_name"
          label="Full name"
          value={form.full_name}
          onInput={(v) => setForm({ ...form, full_name: v })}
          error={errors.full_name}
          maxLength={128}
        />
        <Field id="role" label="Role" error={errors.role}>
          {(aria) => (
            <select {...aria} value={form.role} onChange={(e) => setForm({ ...form, role: (e.currentTarget as HTMLSelectElement).value as Role })}>
              <option value="therapist">therapist</option>
              <option value="admin">admin</option>
            </select>
          )}
        </Field>
      </div>
      <FormMessage message={submission.message} rest={submission.rest} />
      <button type="submit" class="primary" data-testid="create-account">
        Create the account
      </button>
      <p class="muted small">A password is generated and shown once.</p>
    </form>
  );
}

function Assignments({ therapists, patients, onSaved }: { therapists: User[]; patients: Patient[]; onSaved: () => void }) {
  const [message, setMessage] = useState("");
  // What was asked for shows at once (a checkbox that did not tick would look refused);
  // a refusal puts it back.
  const [asked, setAsked] = useState<Record<number, number[]>>({});
  const idsOf = (p: Patient) => asked[p.id] ?? p.therapist_ids;
  if (therapists.length === 0) return <p class="muted">No active therapist accounts yet: create one above.</p>;
  if (patients.length === 0) return <p class="muted">No patients yet: add them on the Patients page.</p>;

  const toggle = async (t: User, p: Patient, on: boolean) => {
    setMessage("");
    const before = idsOf(p);
    const ids = on ? [...new Set([...before, t.id])] : before.filter((id) => id !== t.id);
    setAsked({ ...asked, [p.id]: ids });
    try {
      await unwrap(
        api.PUT("/api/v1/patients/{patient_id}/therapists", {
          params: { path: { patient_id: p.id } },
          body: { therapist_ids: ids },
        }),
      );
      setMessage(`${p.code} is ${on ? "now assigned to" : "no longer assigned to"} ${t.username}.`);
      onSaved();
    } catch (e) {
      setAsked({ ...asked, [p.id]: before });
      setMessage(errorInfo(e).message);
    }
  };

  return (
    <>
      {message ? (
        <p class="notice" role="status" data-testid="assign-message">
          {message}
        </p>
      ) : null}
      <table class="list" data-testid="assignments">
        <thead>
          <tr>
            <th scope="col">Patient</th>
            {therapists.map((t) => (
              <th scope="col" key={t.id}>
                {t.full_name} <span class="muted small">({t.username})</span>
              </th>
            ))}
          </tr>
        </thead>
        <tbody>
          {patients.map((p) => (
            <tr key={p.id}>
              <th scope="row">{p.code}</th>
              {therapists.map((t) => (
                <td key={t.id}>
                  <input
                    type="checkbox"
                    aria-label={`${p.code} assigned to ${t.username}`}
                    checked={idsOf(p).includes(t.id)}
                    onChange={(e) => void toggle(t, p, (e.currentTarget as HTMLInputElement).checked)}
                  />
                </td>
              ))}
            </tr>
          ))}
        </tbody>
      </table>
    </>
  );
}
