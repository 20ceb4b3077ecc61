format: dragbench-baseline 1
suite: collisions
quick: true
provenance:
  dragbench: 0.1.0
  python: 3.11.7
  platform: Linux-6.18.44-fc-v1782-x86_64-with-glibc2.36
  host: vm
  user: root
  command: dragbench compare collisions --quick --engines reference --out /tmp/scenes_t/bl2-reference --save-baseline tests/validation/compare/data/baselines/collisions-quick-reference.yaml
  created: '2026-12-15T04:55:30+00:00'
engines:
  reference:
    version: dragbench 0.1.0 (numba 0.68.1, python 3.11.7)
    options:
      precision: float64
      threads: 1
      skin: null
      stop_if: null
    source_fingerprint: b353eb627ac7badf
figures:
- engine: reference
  case: headon-elastic
  quantity: peak_force
  model: clamped
  value: 169.83072531140593
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: reference
  case: headon-elastic
  quantity: max_overlap
  model: clamped
  value: 0.0001626032691407224
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: reference
  case: headon-elastic
  quantity: contact_time
  model: clamped
  value: 0.0009570757200042799
  tolerance: 1.0e-06
  check_passed: true
  note: Hertz closed form; relative error
- engine: reference
  case: headon-elastic
  quantity: restitution
  model: clamped
  value: 1.0000002986230734
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: reference
  case: headon-damped/clamped
  quantity: peak_force
  model: clamped
  value: 125.17576325670466
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: reference
  case: headon-damped/clamped
  quantity: max_overlap
  model: clamped
  value: 0.0001231892275158285
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: reference
  case: headon-damped/clamped
  quantity: contact_time
  model: clamped
  value: 0.0010573908870187762
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: reference
  case: headon-damped/clamped
  quantity: restitution
  model: clamped
  value: 0.4999675553024733
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: reference
  case: frozen-grain/clamped
  quantity: peak_force
  model: clamped
  value: 189.7309780937631
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: reference
  case: frozen-grain/clamped
  quantity: max_overlap
  model: clamped
  value: 0.00016254916022918293
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: reference
  case: frozen-grain/clamped
  quantity: contact_time
  model: clamped
  value: 0.0013952356402039544
  tolerance: 1.0e-06
  check_passed: true
  note: damped-Hertz ODE (clamped), 1000 steps per contact; relative error
- engine: reference
  case: frozen-grain/clamped
  quantity: restitution
  model: clamped
  value: 0.4999675553027684
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: reference
  case: frozen-layer/clamped
  quantity: peak_force
  model: clamped
  value: 14.309755585477227
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: reference
  case: frozen-layer/clamped
  quantity: max_overlap
  model: clamped
  value: 1.3455894404513387e-05
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: reference
  case: frozen-layer/clamped
  quantity: contact_time
  model: clamped
  value: 0.0018861485381837378
  tolerance: 1.0e-06
  check_passed: true
  note: 'four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha (clamped); 1000 steps per contact; relative
    error'
- engine: reference
  case: frozen-layer/clamped
  quantity: restitution
  model: clamped
  value: 0.39444815071680867
  tolerance: 1.0e-06
  check_passed: true
  note: restitution of sqrt(2) alpha (clamped), e_in = 0.5; absolute error
- engine: reference
  case: co-t1/glass
  quantity: peak_force
  model: clamped
  value: 10697.673913868328
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: reference
  case: co-t1/glass
  quantity: max_overlap
  model: clamped
  value: 0.00027412611138523564
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: reference
  case: co-t1/glass
  quantity: contact_time
  model: clamped
  value: 4.03373571165595e-05
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T1, Hertz closed form (data file); relative error
- engine: reference
  case: co-t1/glass
  quantity: restitution
  model: clamped
  value: 1.0000002986231495
  tolerance: 1.0e-06
  check_passed: true
  note: 'elastic: e_out = 1; absolute error'
- engine: reference
  case: co-t2/al_alloy
  quantity: peak_force
  model: clamped
  value: 11370.688074886319
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: reference
  case: co-t2/al_alloy
  quantity: max_overlap
  model: clamped
  value: 4.971962723984336e-05
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: reference
  case: co-t2/al_alloy
  quantity: contact_time
  model: clamped
  value: 0.0007316188704319611
  tolerance: 1.0e-06
  check_passed: true
  note: Chung & Ooi T2, rigid plane (data file); relative error
- engine: reference
  case: co-t2/al_alloy
  quantity: restitution
  model: clamped
  value: 1.0000002986231677
  tolerance: 1.0e-06
  check_passed: true
  note: 'elastic: e_out = 1; absolute error'
- engine: reference
  case: co-t3/al_oxide/e=0.5/clamped
  quantity: restitution
  model: clamped
  value: 0.5002414665662593
  tolerance: 1.0e-06
  check_passed: true
  note: 'Chung & Ooi T3: e_out = e_in; absolute error'
- engine: reference
  case: co-t4/theta=60
  quantity: restitution
  model: clamped/incremental/elastic-cap
  value: 0.9800587067809403
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: reference
  case: co-t4/theta=60
  quantity: tangential_restitution
  model: clamped/incremental/elastic-cap
  value: 0.8948267566818466
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: reference
  case: co-t4/theta=60
  quantity: angular_velocity
  model: clamped/incremental/elastic-cap
  value: -354.9548539992045
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: reference
  case: co-t4/theta=60
  quantity: restitution
  model: clamped/total/elastic-cap
  value: 0.9800587067809403
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: reference
  case: co-t4/theta=60
  quantity: tangential_restitution
  model: clamped/total/elastic-cap
  value: 0.8948267566818466
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: reference
  case: co-t4/theta=60
  quantity: angular_velocity
  model: clamped/total/elastic-cap
  value: -354.9548539992045
  tolerance: 1.0e-06
  check_passed: true
  note: impulse theory, gross sliding; relative error
- engine: reference
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_0
  model: clamped/incremental/elastic-cap
  value: 2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: reference
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_1
  model: clamped/incremental/elastic-cap
  value: -2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: reference
  case: co-t7/al_alloy_t7/omega=2
  quantity: tangential_velocity
  model: clamped/incremental/elastic-cap
  value: 0.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: V_t'' = 0 [m/s]; absolute error'
- engine: reference
  case: co-t7/al_alloy_t7/omega=2
  quantity: restitution
  model: clamped/incremental/elastic-cap
  value: 0.500241466566489
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
- engine: reference
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_0
  model: clamped/total/elastic-cap
  value: 2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: reference
  case: co-t7/al_alloy_t7/omega=2
  quantity: spin_1
  model: clamped/total/elastic-cap
  value: -2.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: omega'' = omega; relative error'
- engine: reference
  case: co-t7/al_alloy_t7/omega=2
  quantity: tangential_velocity
  model: clamped/total/elastic-cap
  value: 0.0
  tolerance: 1.0e-06
  check_passed: true
  note: 'symmetry: V_t'' = 0 [m/s]; absolute error'
- engine: reference
  case: co-t7/al_alloy_t7/omega=2
  quantity: restitution
  model: clamped/total/elastic-cap
  value: 0.500241466566489
  tolerance: 1.0e-06
  check_passed: true
  note: e_out = e_in; absolute error
