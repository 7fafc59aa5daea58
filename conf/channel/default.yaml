# Paper Table 1 channel; alpha_ol, the LoS pair and the weights are our defaults (docs/concepts/model.md: Interpretations).
defaults:
  - schema
  - _self_

carrier_ghz: 2.0
bandwidth_mhz: 20.0
path_loss_exponent: 2.5
los: urban            # Al-Hourani urban a=9.61, b=0.16; suburban|dense_urban|highrise|custom
chi_los_db: 0.0
chi_nlos_db: 20.0
p_max_dbm: 20.0
p0_dbm: -90.0
alpha_ol: 0.9
n_rb: 100
noise_dbm: -90.0
sinr_th_db: -15.0
fading: rayleigh      # none = mean channel
association: average  # instantaneous = argmax of the faded gain
interference: inter_cell  # co_channel = mean power of each other cell; all = the paper's literal sum
w_pr: 4.0
w_nr: 1.0
los_model: sigmoid    # city = each link LoS or NLoS by an explicit ITU-R P.1410 city (docs/concepts/cities.md)
city:                 # used with los_model=city
  environment: null   # suburban|urban|dense_urban|highrise; null = the same as channel.los
  seed_offset: 0      # the city of scenario seed s is drawn from seed s + seed_offset
  user_height_m: 1.5
  shadowing_sigma_db: 0.0   # log-normal shadowing, exponentially correlated; 0 = none
  decorrelation_m: 50.0
  shadowing_cell_m: 25.0
  condensers: textbook      # stage 1 builds its graph on the sigmoid; city = on the city
