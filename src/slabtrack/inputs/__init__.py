"""Layer 2: random and measured inputs -- bed stiffness models, rail irregularity, seeding, stiffness records."""
