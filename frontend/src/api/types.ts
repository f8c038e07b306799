/** Names for the generated schema's types (src/api/schema.d.ts, from openapi.json). */
import type { components, paths } from "./schema";

type S = components["schemas"];
export type User = S["UserOut"];
export type LoginOut = S["LoginOut"];
export type Patient = S["PatientOut"];
export type PatientCreate = S["PatientCreate"];
export type PatientUpdate = S["PatientUpdate"];
export type RangeOfMotion = S["RangeOfMotionOut"];
export type Calibration = S["CalibrationOut"];
export type Station = S["StationOut"];
export type Booking = S["BookingOut"];
export type BookingCreate = S["BookingCreate"];
export type BookingUpdate = S["BookingUpdate"];
export type Session = S["SessionOut"];
export type SessionStart = S["SessionStart"];
export type FingerStatistic = S["FingerStatisticOut"];
export type SafetyEvent = S["SafetyEventOut"];
export type RunStatus = Session["status"];

export const LIVE_STATUSES: readonly string[] = ["running", "paused", "faulted"];
export type MirrorParameters = S["MirrorParameters"];
export type MirrorSource = MirrorParameters["source"];
export type Take = S["TakeOut"];
/** The take upload's multipart form (its schema's name is FastAPI's, from the view's). */
export type TakeUpload = NonNullable<
  paths["/api/v1/patients/{patient_id}/takes"]["post"]["requestBody"]
>["content"]["multipart/form-data"];
export type LslStream = S["LslStreamOut"];
export type MarkerSet = S["MarkerSetOut"];
