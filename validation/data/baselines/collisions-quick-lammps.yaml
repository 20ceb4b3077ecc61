format: dragbench-baseline 1
suite: collisions
quick: true
provenance:
  dragbench: 0.1.0
  python: 3.11.7
  platform: Linux-7.3.0-fc-v793-x86_64-with-glibc2.36
  host: vm
  user: root
  command: dragbench compare collisions --quick --engines lammps --out /tmp/bl-lammps --save-baseline validation/data/baselines/collisions-quick-lammps.yaml
  created: '2026-12-25T15:50:46+00:00'
engines:
  lammps:
    version: 29 Sep 2021 update 2
    options:
      precision: double
      closest: false
      mpi_ranks: 1
      processors: null
      binary: /usr/bin/lmp
    source_fingerprint: 0f568b3805e59bd3
figures:
- engine: lammps
  case: headon-elastic
  quantity: peak_force
  model: clamped
  value: 169.83072531140553
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: lammps
  case: headon-elastic
  quantity: max_overlap
  model: clamped
  value: 0.00016260326914070147
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: lammps
  case: headon-elastic
  quantity: contact_time
  model: clamped
  value: 0.0009570757200041556
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: lammps
  case: headon-elastic
  quantity: restitution
  model: clamped
  value: 1.0000002986230732
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: headon-damped/clamped
  quantity: peak_force
  model: clamped
  value: 125.17576325666357
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: lammps
  case: headon-damped/clamped
  quantity: max_overlap
  model: clamped
  value: 0.00012318922751573325
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: lammps
  case: headon-damped/clamped
  quantity: contact_time
  model: clamped
  value: 0.0010573908870188241
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: lammps
  case: headon-damped/clamped
  quantity: restitution
  model: clamped
  value: 0.499967555301976
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: frozen-grain/clamped
  quantity: peak_force
  model: clamped
  value: 189.7309780937305
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: lammps
  case: frozen-grain/clamped
  quantity: max_overlap
  model: clamped
  value: 0.00016254916022916273
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: lammps
  case: frozen-grain/clamped
  quantity: contact_time
  model: clamped
  value: 0.0013952356402043085
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: lammps
  case: frozen-grain/clamped
  quantity: restitution
  model: clamped
  value: 0.49996755530242
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: frozen-layer/clamped
  quantity: peak_force
  model: clamped
  value: 14.309755585479232
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: lammps
  case: frozen-layer/clamped
  quantity: max_overlap
  model: clamped
  value: 1.3455894404507092e-05
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: lammps
  case: frozen-layer/clamped
  quantity: contact_time
  model: clamped
  value: 0.0018861485381822503
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: lammps
  case: frozen-layer/clamped
  quantity: restitution
  model: clamped
  value: 0.394448150716422
  tolerance: 1.0e-06
  check_passed: true
  note: restitution of sqrt(2) alpha (clamped), e_in = 0.5; absolute error
- engine: lammps
  case: co-t1/glass
  quantity: peak_force
  model: clamped
  value: 10697.67391386832
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: lammps
  case: co-t1/glass
  quantity: max_overlap
  model: clamped
  value: 0.0002741261113851975
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: lammps
  case: co-t1/glass
  quantity: contact_time
  model: clamped
  value: 4.033735711655897e-05
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: lammps
  case: co-t1/glass
  quantity: restitution
  model: clamped
  value: 1.0000002986231498
  tolerance: 1.0e-06
  check_passed: true
  note: 'elastic: e_out = 1; absolute error'
- engine: lammps
  case: co-t2/al_alloy
  quantity: peak_force
  model: clamped
  value: 11370.688074886359
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: lammps
  case: co-t2/al_alloy
  quantity: max_overlap
  model: clamped
  value: 4.971962723984336e-05
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: lammps
  case: co-t2/al_alloy
  quantity: contact_time
  model: clamped
  value: 0.0007316188704319611
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: lammps
  case: co-t2/al_alloy
  quantity: restitution
  model: clamped
  value: 1.00000029862317
  tolerance: 1.0e-06
  check_passed: true
  note: 'elastic: e_out = 1; absolute error'
- engine: lammps
  case: co-t3/al_oxide/e=0.5/clamped
  quantity: restitution
  model: clamped
  value: 0.5002414665657539
  tolerance: 1.0e-06
  check_passed: true
  note: 'Chung & Ooi T3: e_out = e_in; absolute error'
- engine: lammps
  case: co-t4/theta=60
  quantity: restitution
  model: clamped/incremental/total-cap
  value: 0.9800587067802818
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t4/theta=60
  quantity: coulomb_excess
  model: clamped/incremental/total-cap
  value: 1.1102230246251565e-15
  tolerance: 1.0e-06
  check_passed: true
  note: 'Coulomb bound: tangential impulse <= mu x normal impulse (measured excess over it); absolute error'
- engine: lammps
  case: co-t4/theta=60
  quantity: tangential_restitution
  model: clamped/incremental/total-cap
  value: 0.8948267566818816
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: lammps
  case: co-t4/theta=60
  quantity: angular_velocity
  model: clamped/incremental/total-cap
  value: -355.222531996383
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: lammps
  case: co-t4/theta=60
  quantity: restitution
  model: clamped/total/total-cap
  value: 0.9800587067802818
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t4/theta=60
  quantity: coulomb_excess
  model: clamped/total/total-cap
  value: 1.1102230246251565e-15
  tolerance: 1.0e-06
  check_passed: true
  note: 'Coulomb bound: tangential impulse <= mu x normal impulse (measured excess over it); absolute error'
- engine: lammps
  case: co-t4/theta=60
  quantity: tangential_restitution
  model: clamped/total/total-cap
  value: 0.8948267566818816
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: lammps
  case: co-t4/theta=60
  quantity: angular_velocity
  model: clamped/total/total-cap
  value: -355.222531996383
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: lammps
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_0
  model: clamped/incremental/total-cap
  value: 2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: lammps
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_1
  model: clamped/incremental/total-cap
  value: -2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: lammps
  case: co-t7/al_alloy_t7/omega=2
  quantity: tangential_velocity
  model: clamped/incremental/total-cap
  value: 0.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: V_t'' = 0 [m/s]; absolute error'
- engine: lammps
  case: co-t7/al_alloy_t7/omega=2
  quantity: restitution
  model: clamped/incremental/total-cap
  value: 0.5002414665658306
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_0
  model: clamped/total/total-cap
  value: 2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: lammps
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_1
  model: clamped/total/total-cap
  value: -2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: lammps
  case: co-t7/al_alloy_t7/omega=2
  quantity: tangential_velocity
  model: clamped/total/total-cap
  value: 0.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: V_t'' = 0 [m/s]; absolute error'
- engine: lammps
  case: co-t7/al_alloy_t7/omega=2
  quantity: restitution
  model: clamped/total/total-cap
  value: 0.5002414665658306
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t5/steel/vt=35
  quantity: restitution
  model: clamped/incremental/total-cap
  value: 1.00000029862316
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t5/steel/vt=35
  quantity: tangential_restitution
  model: clamped/incremental/total-cap
  value: 0.91428570148758
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding (x = 23.3 > 7); relative error
- engine: lammps
  case: co-t5/steel/vt=35
  quantity: angular_velocity
  model: clamped/incremental/total-cap
  value: -750.000111983684
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding (x = 23.3 > 7); tolerance + delta_max/R = 0.0065 (torque arm r - O(delta)); relative
    error
- engine: lammps
  case: co-t5/steel/vt=35
  quantity: restitution
  model: clamped/total/total-cap
  value: 1.00000029862316
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t5/steel/vt=35
  quantity: tangential_restitution
  model: clamped/total/total-cap
  value: 0.91428570148758
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding (x = 23.3 > 7); relative error
- engine: lammps
  case: co-t5/steel/vt=35
  quantity: angular_velocity
  model: clamped/total/total-cap
  value: -750.000111983684
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding (x = 23.3 > 7); tolerance + delta_max/R = 0.0065 (torque arm r - O(delta)); relative
    error
- engine: lammps
  case: co-t6/al_alloy_t7/x=0.5
  quantity: restitution
  model: clamped/incremental/total-cap
  value: 0.50024146656576
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t6/al_alloy_t7/x=0.5
  quantity: beta
  model: clamped/incremental/total-cap
  value: -0.5035674520703668
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): beta = x - 1; absolute error'
- engine: lammps
  case: co-t6/al_alloy_t7/x=0.5
  quantity: spin_change
  model: clamped/incremental/total-cap
  value: 0.9928650958592666
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): R(w - w'') = 2.5 mu (1+e) V_n; absolute error'
- engine: lammps
  case: co-t6/al_alloy_t7/x=0.5
  quantity: tangential_impulse
  model: clamped/incremental/total-cap
  value: 0.9928650958592664
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): V_t'' = -mu (1+e) V_n; absolute error'
- engine: lammps
  case: co-t6/al_alloy_t7/x=0.5
  quantity: restitution
  model: clamped/total/total-cap
  value: 0.50024146656576
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t6/al_alloy_t7/x=0.5
  quantity: beta
  model: clamped/total/total-cap
  value: -0.5010096375518036
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): beta = x - 1; absolute error'
- engine: lammps
  case: co-t6/al_alloy_t7/x=0.5
  quantity: spin_change
  model: clamped/total/total-cap
  value: 0.9979807248963933
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): R(w - w'') = 2.5 mu (1+e) V_n; absolute error'
- engine: lammps
  case: co-t6/al_alloy_t7/x=0.5
  quantity: tangential_impulse
  model: clamped/total/total-cap
  value: 0.9979807248963914
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): V_t'' = -mu (1+e) V_n; absolute error'
- engine: lammps
  case: co-t8/al_alloy_t7/x=0.5
  quantity: restitution
  model: clamped/incremental/total-cap
  value: 0.50020480987129
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t8/al_alloy_t7/x=0.5
  quantity: beta
  model: clamped/incremental/total-cap
  value: -0.5036395477550024
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): beta = x - 1; absolute error'
- engine: lammps
  case: co-t8/al_alloy_t7/x=0.5
  quantity: spin_change
  model: clamped/incremental/total-cap
  value: 0.9926482787223601
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): R(w - w'') = 2.5 mu (1+e) V_n; absolute error'
- engine: lammps
  case: co-t8/al_alloy_t7/x=0.5
  quantity: tangential_impulse
  model: clamped/incremental/total-cap
  value: 0.9929024689090832
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): V_t'' = -mu (1+e) V_n; absolute error'
- engine: lammps
  case: co-t8/al_alloy_t7/x=0.5
  quantity: restitution
  model: clamped/total/total-cap
  value: 0.5002046333172699
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: lammps
  case: co-t8/al_alloy_t7/x=0.5
  quantity: beta
  model: clamped/total/total-cap
  value: -0.5028866715891702
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): beta = x - 1; absolute error'
- engine: lammps
  case: co-t8/al_alloy_t7/x=0.5
  quantity: spin_change
  model: clamped/total/total-cap
  value: 0.99415394716657
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): R(w - w'') = 2.5 mu (1+e) V_n; absolute error'
- engine: lammps
  case: co-t8/al_alloy_t7/x=0.5
  quantity: tangential_impulse
  model: clamped/total/total-cap
  value: 0.9944084309593831
  tolerance: 1.0e-06
  check_passed: true
  note: 'impulse theory, gross sliding (x = 0.5 < 1): V_t'' = -mu (1+e) V_n; absolute error'
