format: dragbench-baseline 1
suite: collisions
quick: true
provenance:
  dragbench: 0.1.0
  python: 3.11.7
  platform: Linux-6.18.44-fc-v1782-x86_64-with-glibc2.36
  host: vm
  user: root
  command: dragbench compare collisions --quick --engines yade --out /tmp/scenes_t/bl2-yade --save-baseline tests/validation/compare/data/baselines/collisions-quick-yade.yaml
  created: '2026-12-15T04:56:52+00:00'
engines:
  yade:
    version: 2023.02a
    options:
      precision: double
      closest: false
      threads: 1
      binary: /usr/bin/yade
    source_fingerprint: 5b24ec7d3c6747d3
figures:
- engine: yade
  case: headon-elastic
  quantity: peak_force
  model: clamped
  value: 169.83072531140596
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: yade
  case: headon-elastic
  quantity: max_overlap
  model: clamped
  value: 0.0001626032691407224
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: yade
  case: headon-elastic
  quantity: contact_time
  model: clamped
  value: 0.0009570757200042799
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: yade
  case: headon-elastic
  quantity: restitution
  model: clamped
  value: 1.0000002986230738
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: yade
  case: headon-damped/clamped
  quantity: peak_force
  model: clamped
  value: 125.17576325670463
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: yade
  case: headon-damped/clamped
  quantity: max_overlap
  model: clamped
  value: 0.0001231892275158285
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: yade
  case: headon-damped/clamped
  quantity: contact_time
  model: clamped
  value: 0.0010573908870187762
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: yade
  case: headon-damped/clamped
  quantity: restitution
  model: clamped
  value: 0.4999675553024687
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: yade
  case: frozen-grain/clamped
  quantity: peak_force
  model: clamped
  value: 189.73097809376324
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: yade
  case: frozen-grain/clamped
  quantity: max_overlap
  model: clamped
  value: 0.00016254916022918293
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: yade
  case: frozen-grain/clamped
  quantity: contact_time
  model: clamped
  value: 0.0013952356402039544
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: yade
  case: frozen-grain/clamped
  quantity: restitution
  model: clamped
  value: 0.4999675553027704
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: yade
  case: frozen-layer/clamped
  quantity: peak_force
  model: clamped
  value: 14.309755585477228
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: yade
  case: frozen-layer/clamped
  quantity: max_overlap
  model: clamped
  value: 1.3455894404513387e-05
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: yade
  case: frozen-layer/clamped
  quantity: contact_time
  model: clamped
  value: 0.0018861485381837378
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: yade
  case: frozen-layer/clamped
  quantity: restitution
  model: clamped
  value: 0.39444815071680867
  tolerance: 1.0e-06
  check_passed: true
  note: restitution of sqrt(2) alpha (clamped), e_in = 0.5; absolute error
- engine: yade
  case: co-t1/glass
  quantity: peak_force
  model: clamped
  value: 10697.673913868328
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: yade
  case: co-t1/glass
  quantity: max_overlap
  model: clamped
  value: 0.00027412611138523564
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: yade
  case: co-t1/glass
  quantity: contact_time
  model: clamped
  value: 4.03373571165595e-05
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: yade
  case: co-t1/glass
  quantity: restitution
  model: clamped
  value: 1.0000002986231489
  tolerance: 1.0e-06
  check_passed: true
  note: 'elastic: e_out = 1; absolute error'
- engine: yade
  case: co-t2/al_alloy
  quantity: peak_force
  model: clamped
  value: 11370.688052143218
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: yade
  case: co-t2/al_alloy
  quantity: max_overlap
  model: clamped
  value: 4.971962733927759e-05
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: yade
  case: co-t2/al_alloy
  quantity: contact_time
  model: clamped
  value: 0.000731618871895373
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: yade
  case: co-t2/al_alloy
  quantity: restitution
  model: clamped
  value: 1.0000002986117749
  tolerance: 1.0e-06
  check_passed: true
  note: 'elastic: e_out = 1; absolute error'
- engine: yade
  case: co-t3/al_oxide/e=0.5/clamped
  quantity: restitution
  model: clamped
  value: 0.5002414665770126
  tolerance: 1.0e-06
  check_passed: true
  note: 'Chung & Ooi T3: e_out = e_in; absolute error'
- engine: yade
  case: co-t4/theta=60
  quantity: restitution
  model: clamped/incremental/elastic-cap
  value: 0.9800587067967889
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: yade
  case: co-t4/theta=60
  quantity: tangential_restitution
  model: clamped/incremental/elastic-cap
  value: 0.8948267566810045
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: yade
  case: co-t4/theta=60
  quantity: angular_velocity
  model: clamped/incremental/elastic-cap
  value: -354.687176003681
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: yade
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_0
  model: clamped/incremental/elastic-cap
  value: 2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: yade
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_1
  model: clamped/incremental/elastic-cap
  value: -2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: yade
  case: co-t7/al_alloy_t7/omega=2
  quantity: tangential_velocity
  model: clamped/incremental/elastic-cap
  value: -7.398548010453426e-18
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: V_t'' = 0 [m/s]; absolute error'
- engine: yade
  case: co-t7/al_alloy_t7/omega=2
  quantity: restitution
  model: clamped/incremental/elastic-cap
  value: 0.5002414665664897
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
