import type { Booking, Patient, Station } from "../../api/types";
import { formatDate, formatTime, parseIso } from "../../lib/time";

/** The booking a refused one clashes with (the 409's context), named beside the form. */
export function ClashMessage({
  context,
  patientById,
  stationById,
}: {
  context: Record<string, unknown>;
  patientById?: Map<number, Patient>;
  stationById?: Map<number, Station>;
}) {
  const c = context.clashing_booking as Booking | undefined;
  if (!c || typeof c !== "object") return null;
  return (
    <p class="clash" data-testid="clash">
      Clashes with booking {c.id}: {formatDate(parseIso(c.starts_at) ?? new Date())} {formatTime(c.starts_at, false)}–
      {formatTime(c.ends_at, false)}, {patientById?.get(c.patient_id)?.code ?? `patient ${c.patient_id}`} on{" "}
      {stationById?.get(c.station_id)?.name ?? `station ${c.station_id}`}.
    </p>
  );
}
