"""The subcommands of ``volviz``, one module each: ``add_parser(sub)`` declares its
arguments beside ``run(args)``, the adapter that calls the add-on and returns the JSON
report (a dict)."""

SUBCOMMANDS = (
    "info",
    "import_grid",
    "tf",
    "preview",
    "animate",
    "render",
    "check",
    "probe",
    "streamlines",
    "resample_sph",
    "resample_fe",
    "bake",
    "study",
    "demo",
)
