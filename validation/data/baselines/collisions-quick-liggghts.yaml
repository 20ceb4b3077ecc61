format: dragbench-baseline 1
suite: collisions
quick: true
provenance:
  dragbench: 0.1.0
  python: 3.11.7
  platform: Linux-6.18.44-fc-v1782-x86_64-with-glibc2.36
  host: vm
  user: root
  command: dragbench compare collisions --quick --engines liggghts --out /tmp/scenes_t/bl2-liggghts --save-baseline tests/validation/compare/data/baselines/collisions-quick-liggghts.yaml
  created: '2026-12-15T04:55:48+00:00'
engines:
  liggghts:
    version: 3.8.0
    options:
      precision: double
      closest: false
      mpi_ranks: 1
      processors: null
      binary: /usr/bin/liggghts
    source_fingerprint: c0537d858789c80e
figures:
- engine: liggghts
  case: headon-elastic
  quantity: peak_force
  model: clamped
  value: 169.83072531140553
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: liggghts
  case: headon-elastic
  quantity: max_overlap
  model: clamped
  value: 0.00016260326914070147
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: liggghts
  case: headon-elastic
  quantity: contact_time
  model: clamped
  value: 0.0009570757200041556
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: liggghts
  case: headon-elastic
  quantity: restitution
  model: clamped
  value: 1.0000002986230732
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: liggghts
  case: headon-damped/clamped
  quantity: peak_force
  model: clamped
  value: 125.17576325670451
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: liggghts
  case: headon-damped/clamped
  quantity: max_overlap
  model: clamped
  value: 0.00012318922751584612
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: liggghts
  case: headon-damped/clamped
  quantity: contact_time
  model: clamped
  value: 0.001057390887018762
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: liggghts
  case: headon-damped/clamped
  quantity: restitution
  model: clamped
  value: 0.49996755530247405
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: liggghts
  case: frozen-grain/clamped
  quantity: peak_force
  model: clamped
  value: 189.7309780937767
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: liggghts
  case: frozen-grain/clamped
  quantity: max_overlap
  model: clamped
  value: 0.00016254916022922518
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: liggghts
  case: frozen-grain/clamped
  quantity: contact_time
  model: clamped
  value: 0.0013952356402040377
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: liggghts
  case: frozen-grain/clamped
  quantity: restitution
  model: clamped
  value: 0.49996755530292
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: liggghts
  case: frozen-layer/clamped
  quantity: peak_force
  model: clamped
  value: 14.309755585477223
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: liggghts
  case: frozen-layer/clamped
  quantity: max_overlap
  model: clamped
  value: 1.3455894404507092e-05
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: liggghts
  case: frozen-layer/clamped
  quantity: contact_time
  model: clamped
  value: 0.0018861485381834941
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: liggghts
  case: frozen-layer/clamped
  quantity: restitution
  model: clamped
  value: 0.394448150716808
  tolerance: 1.0e-06
  check_passed: true
  note: restitution of sqrt(2) alpha (clamped), e_in = 0.5; absolute error
- engine: liggghts
  case: co-t1/glass
  quantity: peak_force
  model: clamped
  value: 10697.67391386832
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: liggghts
  case: co-t1/glass
  quantity: max_overlap
  model: clamped
  value: 0.0002741261113851975
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: liggghts
  case: co-t1/glass
  quantity: contact_time
  model: clamped
  value: 4.033735711655897e-05
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: liggghts
  case: co-t1/glass
  quantity: restitution
  model: clamped
  value: 1.0000002986231495
  tolerance: 1.0e-06
  check_passed: true
  note: 'elastic: e_out = 1; absolute error'
- engine: liggghts
  case: co-t2/al_alloy
  quantity: peak_force
  model: clamped
  value: 11370.688074886359
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: liggghts
  case: co-t2/al_alloy
  quantity: max_overlap
  model: clamped
  value: 4.971962723984336e-05
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: liggghts
  case: co-t2/al_alloy
  quantity: contact_time
  model: clamped
  value: 0.0007316188704319611
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: liggghts
  case: co-t2/al_alloy
  quantity: restitution
  model: clamped
  value: 1.0000002986231549
  tolerance: 1.0e-06
  check_passed: true
  note: 'elastic: e_out = 1; absolute error'
- engine: liggghts
  case: co-t3/al_oxide/e=0.5/clamped
  quantity: restitution
  model: clamped
  value: 0.500241466566259
  tolerance: 1.0e-06
  check_passed: true
  note: 'Chung & Ooi T3: e_out = e_in; absolute error'
- engine: liggghts
  case: co-t4/theta=60
  quantity: restitution
  model: clamped/total/elastic-cap
  value: 0.9800587067809382
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: liggghts
  case: co-t4/theta=60
  quantity: tangential_restitution
  model: clamped/total/elastic-cap
  value: 0.8948267566818461
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: liggghts
  case: co-t4/theta=60
  quantity: angular_velocity
  model: clamped/total/elastic-cap
  value: -354.954853999204
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: liggghts
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_0
  model: clamped/total/elastic-cap
  value: 2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: liggghts
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_1
  model: clamped/total/elastic-cap
  value: -2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: liggghts
  case: co-t7/al_alloy_t7/omega=2
  quantity: tangential_velocity
  model: clamped/total/elastic-cap
  value: 0.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: V_t'' = 0 [m/s]; absolute error'
- engine: liggghts
  case: co-t7/al_alloy_t7/omega=2
  quantity: restitution
  model: clamped/total/elastic-cap
  value: 0.5002414665664895
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
