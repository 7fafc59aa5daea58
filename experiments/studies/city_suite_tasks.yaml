# Suite tasks of issue 46, as snippets for the integrator (not read by any code here): merge them
# into the benchmark suite's task list, bump the suite's version, carry the other tasks' records over.
# Every scheme scores on the true city (channel=city); what differs is what the planners plan with.
city:
  # static users: the paper scenario (Table 1) over an urban ITU-R P.1410 city, one per scenario seed
  overrides: [scenario=paper, channel=city]
  reference_graph: grid
  # the normaliser: static_best planned on the true city (what the best held deployment really gets)
  normaliser: {scheme: static_best+city_map, overrides: [+experiment=static_best, algo.channel_model=city, graph=grid]}
  random: {scheme: random_moves, overrides: [graph=grid]}   # the suite's usual 0 point, on the same graph
  # reference lines beside it: the planners a practitioner without a city map has (the textbook sigmoid)
  references:
    - {scheme: static_best, overrides: [+experiment=static_best, graph=grid]}
    - {scheme: tracker, overrides: [+experiment=tracker, graph=grid]}
    - {scheme: oracle, overrides: [+experiment=oracle, graph=grid]}
    - {scheme: oracle+city_map, overrides: [+experiment=oracle, algo.channel_model=city, graph=grid]}
city_mobile:
  # the migration preset (crowds walking between venues) over the same kind of city
  overrides: [scenario=migration, channel=city]
  reference_graph: grid
  normaliser: {scheme: static_best+city_map, overrides: [+experiment=static_best, algo.channel_model=city, graph=grid]}
  random: {scheme: random_moves, overrides: [graph=grid]}
  references:
    - {scheme: static_best, overrides: [+experiment=static_best, graph=grid]}
    - {scheme: tracker, overrides: [+experiment=tracker, graph=grid]}   # the clairvoyant one (H = 10)
    - {scheme: tracker+city_map, overrides: [+experiment=tracker, algo.channel_model=city, graph=grid]}
    - {scheme: oracle+city_map, overrides: [+experiment=oracle, algo.channel_model=city, graph=grid]}
