# The navcal executable is added once app/main.cpp exists.
