"""Glove assessments: the session that measures (``mode: "assessment"``), its results per
finger, and the therapist's confirmation of a measured range of motion."""
