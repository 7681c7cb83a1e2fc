"""The family "law": any car-following law x_n'' = F(h, dv, v; h_back).

F is the acceleration of car n as a function of its headway h = x_{n+1} - x_n, its own speed v, the speed
difference dv = v_{n+1} - v_n and the headway behind it h_back = x_n - x_{n-1}; one parameter, the
model's ``control``, is the parameter of the neutral curve and the critical point. The U, V form of the
paper is the law F = a (U(h) V(h_back) - v) with control a.
"""
