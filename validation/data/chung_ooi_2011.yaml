# Chung & Ooi (2011) particle-impact benchmarks: inputs and expected values used by validation/compare/chung_ooi.py.
#
# provenance:
#   paper: Y. C. Chung and J. Y. Ooi, "Benchmark tests for verifying discrete element modelling codes at particle
#     impact level", Granular Matter 13:643-656 (2011), Tables 1-2 (material properties, test set-ups).
#   inputs: the paper itself was not at hand; the inputs are those of three independent re-implementations that agree
#     on tests 1-4 (YADE examples Test1-4.py, Kratos DEMApplication DEM3D_chung_ooi_tests, PySPH dem examples);
#     test 7 inputs come from Kratos and PySPH only (PySPH's E = 7e+11 for Al alloy is taken as a typo for 7e+10).
#   expected: tests 1-3 are the Hertz closed form (delta_max = (15 m* v^2 / (16 E* sqrt R*))^(2/5),
#     F_max = (4/3) E* sqrt(R*) delta_max^(3/2), t_c = 2.943275184 delta_max / v) for a rigid plane
#     (E* = E/(1-nu^2), R* = R, m* = m) or two identical spheres (R* = R/2, m* = m/2); test 3 asserts e_out = e_in;
#     test 4 in gross sliding (theta > 32.52 deg) is rigid-body impulse theory e_t = 1 - mu (1+e)/tan(theta),
#     R omega = 2.5 mu (1+e) V_n; test 7 (opposite spins, surfaces moving together at the contact) is symmetric:
#     omega' = omega, V_t' = 0.  The tabulated values are recomputed from the closed forms above by
#     validation.compare.chung_ooi.expected_t1_t3 (they agree to the 5 digits given; a test checks it).
#   tolerances (this project's choices, not the paper's): Hertz peak quantities 1e-3 relative at >= 50 steps per
#     contact (the time-step error of a velocity-Verlet Hertz impact at that resolution stays below it);
#     restitution 3e-3 absolute; gross-sliding oblique impacts 1e-2 relative (LAMMPS unittest/granular uses 1 %);
#     symmetric spin 1e-6 (exact by symmetry, round-off only).
#   tests 5, 6, 8: inputs from the Kratos and PySPH re-implementations only (not the paper's own table); PySPH's
#     test 8 puts the sphere on a 5x larger sphere of 1000x density, taken here as a frozen 5R sphere (the
#     limit of infinite mass; m* = m).  Expected values are rigid-body impulse theory where the contact slides
#     throughout (exact for solid spheres, any masses): T5 (e = 1) for x = V_t/(mu V_n) > 7,
#     e_t = 1 - 2 mu V_n/V_t and R omega' = -2.5 mu (1+e) V_n; T6/T8 (contact-point speed V_st = omega R, centre
#     V_t = 0) for x = 3.5 mu (1+e) V_n / V_st < 1, beta = -V'_st/V_st = x - 1, R (omega - omega') =
#     2.5 mu (1+e) V_n and centre V_t' = -mu (1+e) V_n.  In partial slip (T5 x < 7, T6/T8 x > 1) the recoil
#     depends on the tangential model (Mindlin stiffness, spring family, damping: the digitised Chung & Ooi
#     curves of T4 and T5 disagree with each other ~9x at the same normalised incidence) and on each engine's
#     contact-point arms (r - delta/2, r - delta, r: measured up to 9 % apart in spin on polyethylene at x = 1),
#     so there the engines are compared with the reference engine of the same family as information (the
#     pairwise agreement table) and checked against the one model-free statement, the Coulomb bound: the
#     tangential impulse (read from the centre's V_t change and from R omega') is at most mu x the normal one
#     (checked on T4 too).  Tolerances: T5 impulse theory 1e-2 relative (as T4), the spin's widened by delta_max/R because every engine's torque arm is r - O(delta)
#     (the reference engine's r - delta/2 leaves polyethylene's R omega' 1.1 % low); T6/T8 recoil (beta, the spin
#     change over 2.5 mu (1+e) V_n / R, the centre's V_t' over -mu (1+e) V_n) 2e-2 absolute: near x = 1 the
#     contact nearly sticks at the end of the impact, where the spring's compliance matters (the reference
#     engine, 100 steps per contact: beta within 1.2e-2 of x - 1 and the impulses within 1.6e-2 of theory at
#     x = 0.8, within 8e-3 at x = 0.5; validation notes give |d beta| <= 0.02 at x <= 0.8).
units: SI
steps_per_contact: 100
rigid_plane_young_factor: 1.0e+6   # the "rigid" plane: a plane material this many times stiffer (E* within ~1e-6)

tolerances:
  hertz: 1.0e-3
  restitution: 3.0e-3
  gross_sliding: 1.0e-2
  symmetric_spin: 1.0e-6
  cross_engine: 5.0e-3    # partial-slip oblique impacts: engine against the reference engine of the same family
  sliding_recoil: 2.0e-2  # T6/T8 in gross sliding: beta, spin change and tangential impulse over their theory, absolute

materials:
  glass:      {young: 4.8e+10, poisson: 0.20, density: 2800.0}
  limestone:  {young: 2.0e+10, poisson: 0.25, density: 2500.0}
  al_alloy:   {young: 7.0e+10, poisson: 0.30, density: 2699.0}
  mg_alloy:   {young: 4.0e+10, poisson: 0.35, density: 1800.0}
  al_oxide:   {young: 3.8e+11, poisson: 0.23, density: 4000.0}
  cast_iron:  {young: 1.0e+11, poisson: 0.25, density: 7000.0}
  al_alloy_t7: {young: 7.0e+10, poisson: 0.33, density: 2700.0}   # tests 6-8 (Kratos, PySPH)
  steel:      {young: 2.08e+11, poisson: 0.30, density: 7850.0}    # test 5
  polyethylene: {young: 1.0e+9, poisson: 0.40, density: 1400.0}    # test 5
  nylon:      {young: 2.5e+9, poisson: 0.40, density: 1000.0}      # tests 6, 8
  copper:     {young: 1.2e+11, poisson: 0.35, density: 8900.0}

tests:
  1:
    title: two identical spheres, head-on, elastic
    geometry: sphere-sphere
    radius: 0.010
    relative_speed: 20.0
    friction: 0.35          # inactive head-on
    restitution: 1.0
    expected:               # closed form; delta_max [m], peak_force [N], contact_time [s]
      glass:     {max_overlap: 274.113e-6, peak_force: 10696.9, contact_time: 40.339e-6}
      limestone: {max_overlap: 368.304e-6, peak_force: 7108.2, contact_time: 54.201e-6}
  2:
    title: sphere on a rigid plane, normal, elastic
    geometry: sphere-plane
    radius: 0.10
    speed: 0.2
    friction: 0.0
    restitution: 1.0
    expected:
      al_alloy: {max_overlap: 49.717e-6, peak_force: 11369.9, contact_time: 731.657e-6}
      mg_alloy: {max_overlap: 52.123e-6, peak_force: 7232.7, contact_time: 767.066e-6}
  3:
    title: sphere on a rigid plane, normal, restitution swept
    geometry: sphere-plane
    radius: 0.0025
    speed: 3.9
    friction: 0.0
    restitution_inputs: {al_oxide: [0.1, 0.3, 0.5, 0.7, 0.9, 1.0], cast_iron: [0.5, 1.0]}
    quick_restitution_inputs: [0.5]
    expected:               # e_out = e_in; elastic peak values for e = 1
      al_oxide:  {max_overlap: 8.089e-6, peak_force: 615.4, contact_time: 6.105e-6}
      cast_iron: {max_overlap: 17.189e-6, peak_force: 506.8, contact_time: 12.972e-6}
  4:
    title: oblique impact on a rigid plane, |V| fixed, angle swept
    geometry: sphere-plane
    material: al_oxide
    radius: 0.0025
    speed: 3.9
    friction: 0.092
    restitution: 0.98
    tangential_damping_ratio: 0.0   # no tangential damping, as in the impulse theory; realizable in every engine
    gross_sliding_angles: [40.0, 60.0, 80.0]     # > 32.52 deg: impulse theory holds
    partial_slip_angles: [5.0, 20.0]              # model-specific: engines against the reference engine only
    quick_angles: [60.0]
  7:
    title: two identical spheres, head-on, opposite spins (surfaces move together at the contact)
    geometry: sphere-sphere
    radius: 0.10
    normal_speed: 0.2         # each sphere; relative 0.4
    friction: 0.4
    restitution: 0.5
    spins: [0.175, 2.0, 22.0]   # rad/s
    quick_spins: [2.0]
    materials: [al_alloy_t7, copper]
  5:
    title: oblique impact on a rigid plane, V_n fixed, tangential velocity swept
    geometry: sphere-plane
    radius: 0.010             # any (normalised outputs); 1 cm keeps every engine's time step ordinary
    normal_speed: 5.0
    friction: 0.3
    restitution: 1.0
    tangential_damping_ratio: 0.0
    materials: [steel, polyethylene]
    # x = V_t/(mu V_n): gross sliding for x > 7 (V_t > 10.5 m/s)
    gross_sliding_tangential_speeds: [14.0, 35.0, 70.0]     # x = 9.3, 23.3, 46.7
    partial_slip_tangential_speeds: [1.5, 6.0]              # x = 1, 4: model-specific
    quick_tangential_speeds: [35.0]
  6:
    title: spinning sphere on a rigid plane (centre V_t = 0), V_n fixed, spin swept
    geometry: sphere-plane
    radius: 0.10
    normal_speed: 0.2
    friction: 0.4
    restitution: 0.5
    tangential_damping_ratio: 0.0
    materials: [al_alloy_t7, nylon]
    # x = 3.5 mu (1+e) V_n/(omega R) (0.42/(omega R)): gross sliding for x < 1 (omega > 4.2 rad/s)
    gross_sliding_x: [0.2, 0.5, 0.8]
    partial_slip_x: [2.0, 4.0]
    quick_x: [0.5]
  8:
    title: spinning sphere on a larger sphere, V_n fixed, spin swept
    geometry: sphere-sphere
    radius: 0.10
    partner_radius: 0.50      # 5 R, frozen (PySPH: 5 R at 1000x density)
    normal_speed: 0.2
    friction: 0.4
    restitution: 0.5
    tangential_damping_ratio: 0.0
    materials: [al_alloy_t7, nylon]
    gross_sliding_x: [0.2, 0.5, 0.8]
    partial_slip_x: [2.0, 4.0]
    quick_x: [0.5]
