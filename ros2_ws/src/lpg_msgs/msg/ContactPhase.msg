# A time interval with a fixed set of contacts.
# Phase length [s], > 0.
float64 duration 0.0
ContactPatch[] contacts
