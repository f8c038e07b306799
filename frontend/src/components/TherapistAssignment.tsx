import { useState } from "preact/hooks";
import { api, errorInfo, unwrap } from "../api/client";
import type { Patient } from "../api/types";
import { useStore } from "../lib/store";
import { useUsers } from "../lib/entities";
import { auth } from "../state/auth";

/**
 * Who may see the patient. An admin assigns therapists here (the same rule as on the
 * accounts page); a therapist reads who else is assigned (the server lists accounts to
 * admins only, so a therapist sees how many, and whether they are among them).
 */
export function TherapistAssignment({ patient, onSaved }: { patient: Patient; onSaved: () => void }) {
  const session = useStore(auth);
  const me = session.kind === "user" ? session.user : null;
  if (me?.role !== "admin") {
    const others = patient.therapist_ids.filter((id) => id !== me?.id).length;
    const mine = me ? patient.therapist_ids.includes(me.id) : false;
    return (
      <p data-testid="assigned-therapists">
        {mine ? "Assigned to you" : "Not assigned to you"}
        {others ? ` and ${others} other therapist${others === 1 ? "" : "s"}` : ""}.
      </p>
    );
  }
  return <AdminAssignment patient={patient} onSaved={onSaved} />;
}

function AdminAssignment({ patient, onSaved }: { patient: Patient; onSaved: () => void }) {
  const users = useUsers();
  const [message, setMessage] = useState("");
  const [asked, setAsked] = useState<number[] | null>(null); // shown at once; put back if refused
  const current = asked ?? patient.therapist_ids;
  if (users.error) return <p class="error" role="alert">{users.error}</p>;
  if (!users.data) return <p class="muted">Loading…</p>;
  const therapists = users.data.filter((u) => u.role === "therapist" && (u.active || patient.therapist_ids.includes(u.id)));
  if (therapists.length === 0) {
    return <p class="muted">No therapist accounts yet: create one on the Accounts page, then assign it here.</p>;
  }

  const toggle = async (id: number, on: boolean) => {
    setMessage("");
    const before = current;
    const ids = on ? [...new Set([...before, id])] : before.filter((t) => t !== id);
    setAsked(ids);
    try {
      await unwrap(
        api.PUT("/api/v1/patients/{patient_id}/therapists", {
          params: { path: { patient_id: patient.id } },
          body: { therapist_ids: ids },
        }),
      );
      setMessage(ids.length ? "Saved." : "Saved: no therapist sees this patient now, only admins.");
      onSaved();
    } catch (e) {
      setAsked(before);
      setMessage(errorInfo(e).message);
    }
  };

  return (
    <fieldset class="assign" data-testid="assigned-therapists">
      <legend>Therapists who may see this patient</legend>
      {therapists.map((t) => (
        <label class="check" key={t.id}>
          <input
            type="checkbox"
            checked={current.includes(t.id)}
            onChange={(e) => void toggle(t.id, (e.currentTarget as HTMLInputElement).checked)}
          />
          {t.full_name} <span class="muted small">({t.username}{t.active ? "" : ", deactivated"})</span>
        </label>
      ))}
      {message ? (
        <p class="muted small" role="status">
          {message}
        </p>
      ) : null}
    </fieldset>
  );
}
