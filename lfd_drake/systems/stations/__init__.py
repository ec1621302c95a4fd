"""``Make...Station`` builders: plant + sensors (+ partners) in one Diagram with named ports."""
