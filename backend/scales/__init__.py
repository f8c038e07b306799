"""Clinical scales the therapist enters: Fugl-Meyer wrist and hand, ARAT, Box and Block,
Modified Ashworth."""
