# Hilton & Tordesillas (2013): the grain material and set-up of the intruder-drag simulations.
#
# provenance:
#   paper: J. E. Hilton and A. Tordesillas, "Drag force on a spherical intruder in a granular bed at low Froude
#     number", Phys. Rev. E 88, 062203 (2013), Table I ("Simulation parameters used").
#   values: copied from Table I as printed; gravity (9.8 m/s^2), the +-10 % diameter spread and the 1 s
#     transient / 10 s total come from the text of Sec. II (Methodology), beside the table.
units: SI
young: 1.0e+9            # E [Pa]
poisson: 0.3             # nu
restitution: 0.5         # coefficient of restitution
density: 2700.0          # rho [kg/m^3]
intruder_depth: 0.7      # [m] below the mean free surface
intruder_radii: [0.050, 0.075, 0.100, 0.125]   # R [m]
grain_radius: 0.025      # r, mean bed sphere radius [m]
friction_angles: [0.0, 7.5, 15.0, 30.0]        # theta [deg], mu = tan(theta)
# from the text of Sec. II
gravity: 9.8             # [m/s^2]
radius_spread: 0.10      # diameters uniform within +-10 %
speeds: [0.05, 2.5]      # range of intruder speeds [m/s]
transient: 1.0           # [s] settling before averaging
total_time: 10.0         # [s]
