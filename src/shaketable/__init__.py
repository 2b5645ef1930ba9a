"""shaketable: design and simulate the control system of a centrifuge shaking table."""
