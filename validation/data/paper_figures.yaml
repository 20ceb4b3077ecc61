# Hilton & Tordesillas (2013): what the paper states about its results (Figs. 4-7), claim by claim.
#
# provenance:
#   paper: J. E. Hilton and A. Tordesillas, "Drag force on a spherical intruder in a granular bed at low Froude
#     number", Phys. Rev. E 88, 062203 (2013), Sec. III (Results), Figs. 4-7, Eqs. 6-7, Sec. IV (Conclusion).
#   values: only numbers the text prints. The paper prints no table of its data points and no fitted slope,
#     intercept, alpha or beta; its figures are not read here (no digitised copy is kept in the repository),
#     so every quantity the text gives no number for is listed under not_given, and the report says
#     "the paper gives no number" for it. Nothing here is estimated.
#   tolerance: the paper quotes no uncertainty on any of these values; each entry says how the report
#     compares with it.
#
# Each claim: where (section / figure / equation), applies_to (the runs it is stated for), stated (the claim in
# short), quote (the paper's words), values (name: number, as printed),
# not_given (quantities the claim concerns for which the paper gives no number), tolerance (how a measured
# value is compared with the printed one).
format: 1
claims:
  linear_above:
    where: "Sec. III, Fig. 4"
    applies_to: "theta = 15 and 30 deg, R = 50, 75, 100, 125 mm"
    stated: "F̄ linear in Fr above Fr ~ 1, R² > 0.99"
    quote: "Above a Froude number of Fr ~ 1 the force follows a linear trend ... For all Fr > 1 this trend matches a linear model with R^2 > 0.99."
    values:
      r2_min: 0.99        # R^2 of the straight line through the points above Fr = 1
      fr_split: 1.0       # "Fr ~ 1": the transition, approximate as printed
    not_given: [slope, intercept]
    tolerance: "bound as printed: the fit's R^2 must exceed 0.99; the split Fr ~ 1 is approximate (the report splits at Fr = 1)"
  plateau:
    where: "Sec. III, Fig. 4; Sec. IV"
    applies_to: "theta = 15 and 30 deg"
    stated: "F̄ approximately constant below Fr ~ 1"
    quote: "In the cases with friction, the measured force flattens at low Froude numbers, giving a force that appears approximately constant at low velocities."
    values: {}
    not_given: [slope below Fr = 1, plateau force]
    tolerance: "qualitative: no slope is printed; the report calls the slope below Fr = 1 flat when it is below half the slope above, beyond its interval"
  frictionless_no_plateau:
    where: "Sec. III, Fig. 5"
    applies_to: "theta = 0"
    stated: "no plateau below Fr = 1, no transition at Fr = 1"
    quote: "No plateau in the force is found for Fr < 1 and no transition appears to exist at Fr = 1."
    values: {}
    not_given: [slope below Fr = 1]
    tolerance: "qualitative: no number is printed"
  frictionless_sqrt:
    where: "Sec. III, Fig. 5 caption"
    applies_to: "theta = 0"
    stated: "F̄ − const ∝ √Fr"
    quote: "The solid line is a fit to a function of the form F - const ∝ sqrt(Fr)."
    values: {}
    not_given: [const, prefactor of sqrt(Fr)]
    tolerance: "form only: the paper gives neither constant"
  nonzero_intercept:
    where: "Sec. III, text beside Figs. 4 and 5"
    applies_to: "every theta and R"
    stated: "F̄ > 0 as Fr → 0"
    quote: "In all cases, it was found that the drag force was nonzero as the Froude number approached zero."
    values: {}
    not_given: [intercept]
    tolerance: "sign only: the fitted intercept must be > 0"
  kappa:
    where: "Sec. III, Fig. 6, Eq. 6; Sec. IV"
    applies_to: "theta = 0, 7.5, 15, 30 deg, all radii"
    stated: "κ = 1 + Fr/5"
    quote: "The trend of this relationship is well fitted by kappa = 1 + Fr/5 ... for both frictionless and frictional particles."
    values:
      intercept: 1.0      # kappa at Fr = 0
      slope: 0.2          # d kappa / d Fr = 1/5
    not_given: []
    tolerance: "no uncertainty printed ('well fitted by'): the measured intercept's and slope's 95 % intervals must contain 1 and 1/5"
  power:
    where: "Sec. III, Fig. 7, Eq. 7; Abstract; Sec. IV"
    applies_to: "every theta (theta = 0 included), all radii"
    stated: "F√(gR)/n = α + βv, linear, α > 0 and β > 0"
    quote: "F sqrt(gR)/n = alpha + beta v ... The relationship is dependent on intergrain friction, but linear for all cases considered ... The zero friction case has both a nonzero intercept and slope. (Abstract:) ... obeys a linear relationship with the imposed intruder velocity, independent of the intruder dimensions."
    values: {}
    not_given: [alpha, beta]
    tolerance: "form and signs only: linear, alpha > 0 and beta > 0; the paper gives no value of alpha or beta for any theta"
    note: "Sec. IV restates Eq. 7 as F/n = alpha/sqrt(gR) + beta Fr; with Fr = 2v/sqrt(gR) (Sec. I) Eq. 7 gives beta Fr / 2. The report tests Eq. 7 as numbered."
