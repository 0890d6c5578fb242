name: s_prime
