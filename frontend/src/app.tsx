import { useEffect } from "preact/hooks";
import { serverReachable } from "./api/client";
import { EStop } from "./components/EStop";
import { useStore } from "./lib/store";
import { href, useRoute } from "./lib/router";
import { AccountsPage } from "./pages/Accounts";
import { AuditLogPage } from "./pages/AuditLog";
import { ConsolePage } from "./pages/console/ConsolePage";
import { LoginPage } from "./pages/Login";
import { PatientPage } from "./pages/Patient";
import { PatientsPage } from "./pages/Patients";
import { SchedulePage } from "./pages/schedule/SchedulePage";
import { BenchPage } from "./pages/Bench";
import { SessionSummaryPage } from "./pages/SessionSummary";
import { auth, formatDuration, idleWarning, logout, restore, stayLoggedIn } from "./state/auth";
import { stations } from "./state/live";

function Banners() {
  const reachable = useStore(serverReachable);
  const warning = useStore(idleWarning);
  return (
    <div class="banners">
      {reachable ? null : (
        <div class="banner banner--error" role="alert" data-testid="banner-offline">
          The server cannot be reached. Retrying… The glove's safety does not depend on this
          page: a session nobody watches pauses by itself.
        </div>
      )}
      {warning === null ? null : (
        <div class="banner banner--warn" role="alert" data-testid="banner-idle">
          You will be logged off in {formatDuration(warning)} for inactivity.{" "}
          <button type="button" onClick={() => void stayLoggedIn()}>
            Stay logged in
          </button>
        </div>
      )}
    </div>
  );
}

function LiveBadge() {
  // The stations' list (polled every 2 s) says what runs, whoever started it.
  const live = useStore(stations).filter((s) => s.run_id !== null && s.run_id !== undefined);
  if (live.length === 0) return null;
  return (
    <a class="live-badge" href={href(["console", live[0]?.id ?? ""])}>
      {live.length === 1 ? "1 session live" : `${live.length} sessions live`}
    </a>
  );
}

const NAV: [string, string][] = [
  ["console", "Session console"],
  ["patients", "Patients"],
  ["schedule", "Schedule"],
];
const ADMIN_NAV: [string, string][] = [
  ["accounts", "Accounts"],
  ["audit", "Audit log"],
];

export function App() {
  const a = useStore(auth);
  const route = useRoute();

  useEffect(() => {
    void restore();
  }, []);

  if (route.path[0] === "bench" && window.__PAMDASH_PERF__ === true) {
    return <BenchPage hz={Number(route.query.get("hz")) || 60} />;
  }
  if (a.kind === "loading") return <p class="boot">Loading pamdash…</p>;
  if (a.kind === "anonymous") {
    return (
      <>
        <Banners />
        <LoginPage message={a.message} />
      </>
    );
  }
  const [page = "console", ...rest] = route.path;
  let body;
  if (page === "patients" && rest[0]) body = <PatientPage id={Number(rest[0])} />;
  else if (page === "patients") body = <PatientsPage query={route.query} />;
  else if (page === "schedule") body = <SchedulePage query={route.query} />;
  else if (page === "sessions" && rest[0]) body = <SessionSummaryPage id={Number(rest[0])} />;
  else if (page === "accounts" && a.user.role === "admin") body = <AccountsPage />;
  else if (page === "audit" && a.user.role === "admin") body = <AuditLogPage />;
  else body = <ConsolePage stationId={rest[0] ? Number(rest[0]) : null} query={route.query} />;

  return (
    <>
      <header class="topbar">
        <EStop />
        <a class="skip" href="#main" onClick={(e) => { e.preventDefault(); document.getElementById("main")?.focus(); }}>
          Skip to content
        </a>
        <nav aria-label="Main">
          <span class="brand">pamdash</span>
          {[...NAV, ...(a.user.role === "admin" ? ADMIN_NAV : [])].map(([key, label]) => (
            <a key={key} href={href([key])} aria-current={page === key ? "page" : undefined}>
              {label}
            </a>
          ))}
          <LiveBadge />
        </nav>
        <div class="who">
          <span data-testid="who">
            {a.user.full_name} <span class="muted">({a.user.role})</span>
          </span>
          <button type="button" onClick={() => void logout()} data-testid="logout">
            Log out
          </button>
        </div>
      </header>
      <Banners />
      <main id="main" tabIndex={-1}>
        {body}
      </main>
    </>
  );
}
