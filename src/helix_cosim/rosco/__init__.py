"""NREL ROSCO (the compiled ``libdiscon.so`` of the ``rosco`` package) behind our controller
contract: ``tuning`` writes its DISCON.IN for our turbine with ROSCO's own toolbox (build
time, needs the ``rosco`` package), ``infile`` edits entries of such a file, ``discon`` calls
a private copy of the library per controller instance (run time, needs only the library
files). See docs/control.md, "ROSCO controller FMU"."""
