"""Reports and exports of a patient's therapy: PDF for people, CSV and JSON for analysis,
FHIR for the hospital record.

The modules hold no HTTP: :mod:`~backend.reports.history` gathers what was stored (plain,
frozen records), :mod:`~backend.reports.analytics` computes the numbers the reports show
and :mod:`~backend.reports.summary` puts them in words, :mod:`~backend.reports.pdf` sets the
two PDF reports with the layout kit :mod:`~backend.reports.layout` and the plots of
:mod:`~backend.reports.charts`, :mod:`~backend.reports.exports` writes CSV and JSON,
:mod:`~backend.reports.fhir` builds the FHIR Bundle; :mod:`~backend.reports.views` holds
the thin routes. Angles are
radians in the records and exports (as everywhere in the API) and degrees in the PDFs,
where clinicians read them.
"""
